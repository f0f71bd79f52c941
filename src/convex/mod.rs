//! The convex cross-check (issue 7, in progress): quadratic models of the maps at
//! the speeds a fixed engine schedule and gear give ([`fit`]). The second-order
//! cone programme on top of them is not built yet.

pub mod fit;
