//! A controller in another process (any language), speaking JSON lines over
//! its stdin and stdout: docs/score-protocol.md is the protocol.
//!
//! At the first step emsbench sends one `start` line (the trip and the
//! vehicle's constants); then, every step, one `step` line with the
//! observation and the step's battery-feasible candidates, from the same
//! candidate table and battery step every strategy uses, and reads one line
//! back: `{"candidate": INDEX}` (optionally with `"s"`, the controller's
//! equivalence factor, recorded in the trajectory). After the last step its
//! stdin closes (end of file), and a process still running 0.2 s later is
//! killed. Floats are written in the shortest form that
//! reads back to the same f64 (serde_json's), so a controller computes on the
//! exact figures the Rust strategies see.
//!
//! A controller that cannot be started, exits, takes longer than the step
//! timeout, answers what is not that JSON, or names a candidate that is not
//! one of the step's feasible ones fails the case: `decide` returns `None`
//! and [`Strategy::failure`] says why (with the last lines of its stderr);
//! the process is killed.

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::sim::{StepContext, Strategy, TripInfo};

/// Bytes of a controller's stderr kept for the failure message.
const STDERR_KEPT_BYTES: usize = 4096;

/// Longest answer line read \[bytes\] (a longer one is garbage).
const MAX_ANSWER_BYTES: u64 = 1 << 16;

/// Polls (10 ms apart) a controller gets to exit after its stdin closes.
const EXIT_GRACE_POLLS: usize = 20;

/// The protocol's version, in the `start` line.
pub const PROTOCOL_VERSION: u32 = 1;

/// How to start the controller and how long it may think.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalSettings {
    /// The command line, run by `sh -c` (so it may carry arguments).
    pub command: String,
    /// Longest wait for one answer (the first includes the process's start).
    pub step_timeout: Duration,
}

/// An external-process controller (see the module's docs).
pub struct External {
    settings: ExternalSettings,
    name: String,
    process: Option<Process>,
    failure: Option<String>,
    last_s: Option<f64>,
    /// Feasible indices of the step being decided (reused buffer).
    feasible: Vec<usize>,
    line: String,
}

struct Process {
    child: Child,
    stdin: Option<ChildStdin>,
    answers: Receiver<std::io::Result<String>>,
    stderr: Arc<Mutex<Vec<u8>>>,
}

impl Drop for Process {
    fn drop(&mut self) {
        // A controller is never left running: its stdin closes (end of the
        // trip), it gets a moment to exit, and is killed if it lingers.
        drop(self.stdin.take());
        for _ in 0..EXIT_GRACE_POLLS {
            if matches!(self.child.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The first line: what the controller knows before the trip.
#[derive(Serialize)]
struct Start<'a> {
    r#type: &'static str,
    protocol: u32,
    trip: TripLine,
    vehicle: VehicleLine<'a>,
}

#[derive(Serialize)]
struct TripLine {
    estimated_distance_m: f64,
    soc_init: f64,
    soc_final: f64,
    s_dis: f64,
    s_chg: f64,
    s_sustain: f64,
}

#[derive(Serialize)]
struct VehicleLine<'a> {
    name: &'a str,
    lhv_j_per_g: f64,
    start_fuel_g: f64,
    capacity_ah: f64,
    soc_min: f64,
    soc_max: f64,
}

/// One step's line.
#[derive(Serialize)]
struct StepLine<'a> {
    r#type: &'static str,
    k: usize,
    time_s: f64,
    dt_s: f64,
    speed_mps: f64,
    accel_mps2: f64,
    grade: f64,
    wheel_power_w: f64,
    distance_m: f64,
    soc: f64,
    engine_on: bool,
    engine_on_for_s: f64,
    engine_temp_k: Option<f64>,
    candidates: &'a [CandidateLine],
}

/// One feasible candidate of a step.
#[derive(Serialize)]
struct CandidateLine {
    index: usize,
    fuel_g: f64,
    starts: bool,
    engine_on: bool,
    power_w: f64,
    chemical_w: f64,
    loss_w: f64,
    current_a: f64,
    soc_next: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Answer {
    candidate: usize,
    #[serde(default)]
    s: Option<f64>,
}

impl External {
    /// A controller run by `settings.command`, named `name` in reports.
    pub fn new(name: impl Into<String>, settings: ExternalSettings) -> Self {
        External {
            settings,
            name: name.into(),
            process: None,
            failure: None,
            last_s: None,
            feasible: Vec::new(),
            line: String::new(),
        }
    }

    fn spawn(&self) -> Result<Process, String> {
        let mut child = Command::new("sh")
            .arg("-c")
            .arg(&self.settings.command)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot start `{}`: {e}", self.settings.command))?;
        let (stdin, stdout, stderr) =
            match (child.stdin.take(), child.stdout.take(), child.stderr.take()) {
                (Some(i), Some(o), Some(e)) => (i, o, e),
                _ => return Err("the controller's pipes did not open".into()),
            };
        let (tx, answers) = channel();
        // A reader thread per pipe: the step's wait is a channel's timeout,
        // and a controller that fills its stderr never blocks on it.
        std::thread::spawn(move || {
            let mut r = BufReader::new(stdout);
            loop {
                let mut line = String::new();
                let got = (&mut r).take(MAX_ANSWER_BYTES).read_line(&mut line);
                let end = matches!(got, Ok(0) | Err(_));
                if tx.send(got.map(|_| line)).is_err() || end {
                    break;
                }
            }
        });
        let kept = Arc::new(Mutex::new(Vec::new()));
        let sink = Arc::clone(&kept);
        std::thread::spawn(move || {
            let mut r = stderr;
            let mut buf = [0u8; 1024];
            while let Ok(n) = r.read(&mut buf) {
                if n == 0 {
                    break;
                }
                if let Ok(mut k) = sink.lock() {
                    k.extend_from_slice(&buf[..n]);
                    let excess = k.len().saturating_sub(STDERR_KEPT_BYTES);
                    k.drain(..excess);
                }
            }
        });
        Ok(Process {
            child,
            stdin: Some(stdin),
            answers,
            stderr: kept,
        })
    }

    /// The controller's stderr tail, for a message (`""` when silent).
    fn stderr_tail(p: &Process) -> String {
        // Give the reader a moment to take what a dying process wrote last.
        std::thread::sleep(Duration::from_millis(50));
        let text = p
            .stderr
            .lock()
            .map(|k| String::from_utf8_lossy(&k).into_owned())
            .unwrap_or_default();
        let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
        match lines.len() {
            0 => String::new(),
            n => format!(
                "; its stderr ends: {}",
                lines[n.saturating_sub(3)..].join(" | ")
            ),
        }
    }

    fn send(p: &mut Process, line: &str) -> Result<(), String> {
        let Some(stdin) = p.stdin.as_mut() else {
            return Err("the controller's stdin is closed".into());
        };
        stdin
            .write_all(line.as_bytes())
            .and_then(|_| stdin.write_all(b"\n"))
            .and_then(|_| stdin.flush())
            .map_err(|e| format!("cannot write to the controller ({e}): it has exited"))
    }

    fn try_decide(&mut self, ctx: &StepContext) -> Result<Option<usize>, String> {
        if ctx.k == 0 || self.process.is_none() {
            self.process = None;
            let mut p = self.spawn()?;
            Self::send(&mut p, &start_message(ctx)?)?;
            self.process = Some(p);
        }
        let Some(line) = step_message(ctx, &mut self.feasible)? else {
            // The battery's failure, not the controller's: the simulator says
            // which limit binds.
            return Ok(None);
        };
        let timeout = self.settings.step_timeout;
        let p = self.process.as_mut().expect("spawned above");
        if let Err(e) = Self::send(p, &line) {
            return Err(format!("{e}{}", Self::stderr_tail(p)));
        }
        let answer = match p.answers.recv_timeout(timeout) {
            Ok(Ok(a)) if !a.is_empty() => a,
            Ok(Ok(_)) | Ok(Err(_)) | Err(RecvTimeoutError::Disconnected) => {
                let status = p.child.wait().map_or("?".into(), |s| s.to_string());
                return Err(format!(
                    "the controller exited ({status}) without answering{}",
                    Self::stderr_tail(p)
                ));
            }
            Err(RecvTimeoutError::Timeout) => {
                return Err(format!(
                    "no answer within the step timeout of {:.3} s (the controller hangs or is too slow; `--step-timeout` sets it)",
                    timeout.as_secs_f64()
                ));
            }
        };
        self.line = answer;
        let (candidate, s) = parse_answer(&self.line, &self.feasible)?;
        self.last_s = s;
        Ok(Some(candidate))
    }
}

/// The `start` line of the trip `ctx` belongs to (JSON text, no newline).
pub fn start_message(ctx: &StepContext) -> Result<String, String> {
    let b = &ctx.model.vehicle.config.battery;
    let start = Start {
        r#type: "start",
        protocol: PROTOCOL_VERSION,
        trip: TripLine {
            estimated_distance_m: ctx.trip.estimated_distance_m,
            soc_init: ctx.trip.soc_init,
            soc_final: ctx.trip.soc_final,
            s_dis: ctx.trip.factors.s_dis,
            s_chg: ctx.trip.factors.s_chg,
            s_sustain: ctx.trip.factors.s_sustain,
        },
        vehicle: VehicleLine {
            name: &ctx.model.vehicle.config.name,
            lhv_j_per_g: ctx.model.vehicle.engine.lhv_j_per_g,
            start_fuel_g: ctx.model.vehicle.engine.start_fuel_g,
            capacity_ah: ctx.model.vehicle.battery.capacity_ah,
            soc_min: b.soc_min,
            soc_max: b.soc_max,
        },
    };
    serde_json::to_string(&start).map_err(|e| e.to_string())
}

/// The `step` line of `ctx` (JSON text, no newline), with the indices of its
/// battery-feasible candidates in `feasible` (ascending); `None` when no
/// candidate keeps the battery within its limits (nothing to ask). One
/// function for every controller outside Rust (a process, a Python policy),
/// so they all see the same observation.
pub fn step_message(
    ctx: &StepContext,
    feasible: &mut Vec<usize>,
) -> Result<Option<String>, String> {
    let t = ctx.table;
    let mut candidates = Vec::with_capacity(t.len());
    feasible.clear();
    for i in 0..t.len() {
        let Ok(b) = ctx.battery(i) else { continue };
        feasible.push(i);
        candidates.push(CandidateLine {
            index: i,
            fuel_g: ctx.fuel_with_start_g(i),
            starts: t.engine_on[i] && !ctx.engine_on,
            engine_on: t.engine_on[i],
            power_w: t.power_w[i],
            chemical_w: b.chemical_w,
            loss_w: b.loss_w,
            current_a: b.current_a,
            soc_next: b.soc_next,
        });
    }
    if candidates.is_empty() {
        return Ok(None);
    }
    let d = &t.demand;
    serde_json::to_string(&StepLine {
        r#type: "step",
        k: ctx.k,
        time_s: ctx.time_s,
        dt_s: d.dt_s,
        speed_mps: d.speed_mps,
        accel_mps2: d.accel_mps2,
        grade: d.grade,
        wheel_power_w: d.wheel_power_w,
        distance_m: ctx.distance_m,
        soc: ctx.soc,
        engine_on: ctx.engine_on,
        engine_on_for_s: ctx.engine_on_for_s,
        engine_temp_k: ctx.engine_temp_k,
        candidates: &candidates,
    })
    .map(Some)
    .map_err(|e| e.to_string())
}

/// An answer line read against the step's `feasible` indices: the candidate
/// and the optional `s`, or why the answer is refused (not the protocol's
/// object, a candidate that is not feasible, an `s` that is not finite).
pub fn parse_answer(line: &str, feasible: &[usize]) -> Result<(usize, Option<f64>), String> {
    let a: Answer = serde_json::from_str(line.trim()).map_err(|e| {
        let shown: String = line.trim().chars().take(80).collect();
        format!("the answer `{shown}` is not {{\"candidate\": INDEX}} ({e})")
    })?;
    if feasible.binary_search(&a.candidate).is_err() {
        return Err(format!(
            "the answer names candidate {}, which is not one of the step's {} feasible candidates",
            a.candidate,
            feasible.len()
        ));
    }
    if let Some(s) = a.s.filter(|s| !s.is_finite()) {
        return Err(format!("the answer's `s` {s} is not a finite number"));
    }
    Ok((a.candidate, a.s))
}

impl Strategy for External {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self, _trip: &TripInfo) {
        self.process = None;
        self.failure = None;
        self.last_s = None;
    }

    fn decide(&mut self, ctx: &StepContext) -> Option<usize> {
        if self.failure.is_some() {
            return None;
        }
        match self.try_decide(ctx) {
            Ok(i) => i,
            Err(reason) => {
                self.failure = Some(reason);
                self.process = None;
                None
            }
        }
    }

    fn failure(&self) -> Option<String> {
        self.failure.clone()
    }

    fn equivalence_factor(&self) -> Option<f64> {
        self.last_s
    }
}
