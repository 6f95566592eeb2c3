//! What flows between the stages: every queue carries a [`Held`] value (the value and the clock
//! hold that keeps a simulated instant open until the receiver is done with it), and the
//! recorder's queue carries [`Record`]s, one per thing worth logging (defined beside the
//! [`RunObserver`](crate::runtime::RunObserver) that receives them).

pub use crate::runtime::observer::Record;
use crate::sensors::{Clock, Hold};

/// A message between stages: the value and the [`Hold`] that keeps a simulated clock still
/// until the receiving stage has dealt with it.
#[derive(Debug)]
pub struct Held<T> {
    /// What is sent.
    pub value: T,
    /// Dropped by the receiver when done with `value`.
    pub hold: Hold,
}

impl<T> Held<T> {
    /// `value` with a fresh hold of `clock`.
    pub fn new(value: T, clock: &dyn Clock) -> Self {
        Self {
            value,
            hold: clock.hold(),
        }
    }
}
