//! The held-out test set of a score: drawn from a seed.

use chacha20::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use serde::Serialize;

use crate::cycle::{self, synth, DriveCycle};
use crate::error::CycleError;

/// What to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct TestSetSpec {
    /// The seed of the draw (the scorer's, not the entrant's).
    pub seed: u64,
    /// The standard cycles the controller was trained or tuned on: left out.
    pub train: Vec<String>,
    /// Generated cycles in the set.
    pub generated: usize,
    /// Each generated cycle's duration before its final stop \[min\].
    pub minutes: f64,
    /// Include the standard cycles not trained on (else only generated ones).
    pub standard: bool,
}

impl Default for TestSetSpec {
    fn default() -> Self {
        TestSetSpec {
            seed: 0,
            train: Vec::new(),
            generated: 3,
            minutes: 20.0,
            standard: true,
        }
    }
}

/// How a generated test cycle was made.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Generated {
    /// The two standard cycles it is like.
    pub like: Vec<String>,
    /// Its generator seed.
    pub seed: u64,
}

/// One cycle of the test set.
#[derive(Debug, Clone)]
pub struct TestCycle {
    /// Its name (a standard name, or the generated cycle's).
    pub name: String,
    /// `None` for a standard cycle.
    pub generated: Option<Generated>,
    /// The cycle.
    pub cycle: DriveCycle,
}

impl TestCycle {
    /// The cycle as `time_s,speed_mps` CSV in the shortest round-trip form
    /// (it reloads to the same bits).
    pub fn csv(&self) -> String {
        let mut s = String::from("time_s,speed_mps\n");
        for (t, v) in self.cycle.time_s().iter().zip(self.cycle.speed_mps()) {
            s.push_str(&format!("{t},{v}\n"));
        }
        s
    }
}

/// Draws the test set: the standard cycles not in `train` (in the catalogue's
/// order), then `generated` cycles, each like two distinct standard cycles
/// drawn from the seed's ChaCha8 stream, with a generator seed from the same
/// stream. A training name that is not a standard cycle is refused (a typo
/// would leave the cycle in the test set).
pub fn draw(spec: &TestSetSpec) -> Result<Vec<TestCycle>, CycleError> {
    let names = cycle::builtin_names();
    if let Some(t) = spec.train.iter().find(|t| !names.contains(&t.as_str())) {
        return Err(CycleError::Unknown {
            name: t.clone(),
            known: names.join(", "),
        });
    }
    let mut out = Vec::new();
    if spec.standard {
        for n in names.iter().filter(|n| !spec.train.iter().any(|t| t == *n)) {
            let c = cycle::builtin(n).expect("a standard name");
            out.push(TestCycle {
                name: n.to_string(),
                generated: None,
                cycle: c,
            });
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    for _ in 0..spec.generated {
        let a = below(&mut rng, names.len());
        let b = (a + 1 + below(&mut rng, names.len() - 1)) % names.len();
        let like = vec![names[a].to_string(), names[b].to_string()];
        // 20 bits: a seed short enough to retype (`cycles generate --seed`).
        let seed = rng.next_u64() >> 44;
        let c = synth::generate(&like, seed, spec.minutes)?;
        out.push(TestCycle {
            name: c.name().to_string(),
            generated: Some(Generated { like, seed }),
            cycle: c,
        });
    }
    if out.is_empty() {
        return Err(CycleError::Generator(
            "the test set is empty: every standard cycle is named as training and no cycle is generated (`--generated N`)".into(),
        ));
    }
    Ok(out)
}

/// An index below `n` from one draw (the high word of the 64 × n product).
fn below(rng: &mut ChaCha8Rng, n: usize) -> usize {
    ((u128::from(rng.next_u64()) * n as u128) >> 64) as usize
}
