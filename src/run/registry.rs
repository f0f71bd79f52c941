//! The method registry: the methods a run knows by name (the DP, PMP, the
//! causal strategies) and the user strategies that join them.

use crate::error::StrategyError;
use crate::sim::Strategy;
use crate::strategy::{self, StrategySettings};

/// A causal strategy's constructor: a fresh controller from the run's settings.
pub type StrategyFactory = std::sync::Arc<
    dyn Fn(&StrategySettings) -> Result<Box<dyn Strategy>, StrategyError> + Send + Sync,
>;

/// A method a run can score: the DP (the reference), PMP, or a causal strategy
/// built by its factory.
#[derive(Clone)]
pub enum Method {
    /// Dynamic programming: the global optimum.
    Dp,
    /// Pontryagin shooting.
    Pmp,
    /// A causal strategy on the simulator.
    Causal(StrategyFactory),
}

/// The methods a run knows by name, in order. [`Registry::builtin`] holds the
/// suite's own; user code adds its strategies with [`Registry::register`], and
/// they join a run and its report like any other (see `examples/user_strategy.rs`).
#[derive(Clone)]
pub struct Registry {
    methods: Vec<(String, Method)>,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.names()).finish()
    }
}

impl Default for Registry {
    fn default() -> Self {
        Self::builtin()
    }
}

impl Registry {
    /// The suite's methods: `dp`, `pmp`, and the causal strategies of
    /// [`strategy::NAMES`] but `ecms-const` (it needs its factor: register it
    /// with one).
    pub fn builtin() -> Self {
        let mut r = Registry {
            methods: vec![("dp".into(), Method::Dp), ("pmp".into(), Method::Pmp)],
        };
        for name in strategy::NAMES.iter().filter(|&&n| n != "ecms-const") {
            let owned = name.to_string();
            r.methods.push((
                owned.clone(),
                Method::Causal(std::sync::Arc::new(move |st: &StrategySettings| {
                    strategy::build(&owned, st, None)
                })),
            ));
        }
        r
    }

    /// Adds a causal strategy under `name` (lower-case letters, digits, `-`, `_`:
    /// it names files; not taken already).
    pub fn register(
        &mut self,
        name: &str,
        factory: impl Fn(&StrategySettings) -> Result<Box<dyn Strategy>, StrategyError>
            + Send
            + Sync
            + 'static,
    ) -> Result<&mut Self, StrategyError> {
        let bad = |reason: &str| StrategyError::BadName {
            name: name.to_string(),
            reason: reason.to_string(),
        };
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_')
        {
            return Err(bad("use lower-case letters, digits, `-` and `_`"));
        }
        if self.get(name).is_some() {
            return Err(bad("the name is taken"));
        }
        self.methods.push((
            name.to_string(),
            Method::Causal(std::sync::Arc::new(factory)),
        ));
        Ok(self)
    }

    /// The method of `name`.
    pub fn get(&self, name: &str) -> Option<&Method> {
        self.methods.iter().find(|(n, _)| n == name).map(|(_, m)| m)
    }

    /// The names, in order.
    pub fn names(&self) -> Vec<&str> {
        self.methods.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// Checks that every name of `strategies` is known: the error lists them.
    pub fn check(&self, strategies: &[String]) -> Result<(), StrategyError> {
        match strategies.iter().find(|s| self.get(s).is_none()) {
            Some(s) => Err(StrategyError::Unknown {
                name: s.clone(),
                available: self.names().join(", "),
            }),
            None => Ok(()),
        }
    }
}
