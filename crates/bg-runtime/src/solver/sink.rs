//! Where the driver puts its samples: a [`Trajectory`] with the model's outputs, or a caller's callback.

use super::Trajectory;
use crate::model::{Model, RhsError};

/// Where the driver puts the samples.
pub(super) trait Sink {
    /// Record the state `y` at time `t` (an output time, or on failure the
    /// last accepted state).
    fn record(&mut self, t: f64, y: &[f64]) -> Result<(), RhsError>;
    /// The last recorded time.
    fn last_time(&self) -> Option<f64>;
    /// Record `y` at `t` after [`Sink::record`] failed (outputs as NaN).
    fn record_failed(&mut self, t: f64, y: &[f64]);
    /// The number of samples to expect (a capacity hint).
    fn reserve(&mut self, _samples: usize) {}
}

/// The sink of [`simulate`](super::simulate): the trajectory with the model's outputs.
pub(super) struct Recorder<'a, M: Model + ?Sized> {
    pub(super) model: &'a M,
    pub(super) traj: Trajectory,
    pub(super) n_out: usize,
    pub(super) out_buf: Vec<f64>,
}

impl<M: Model + ?Sized> Sink for Recorder<'_, M> {
    fn record(&mut self, t: f64, y: &[f64]) -> Result<(), RhsError> {
        if self.n_out > 0 {
            self.model.outputs(t, y, &mut self.out_buf)?;
        }
        self.traj.times.push(t);
        self.traj.states.push(y);
        self.traj.outputs.push(&self.out_buf);
        Ok(())
    }
    fn last_time(&self) -> Option<f64> {
        self.traj.times.last().copied()
    }
    fn record_failed(&mut self, t: f64, y: &[f64]) {
        self.out_buf.iter_mut().for_each(|v| *v = f64::NAN);
        self.traj.times.push(t);
        self.traj.states.push(y);
        self.traj.outputs.push(&self.out_buf);
    }
    fn reserve(&mut self, samples: usize) {
        self.traj.times.reserve(samples);
        self.traj.states.reserve(samples);
        self.traj.outputs.reserve(samples);
    }
}

/// The sink of [`simulate_with`](super::simulate_with): a callback, no outputs.
pub(super) struct Callback<F> {
    pub(super) f: F,
    pub(super) last: Option<f64>,
}

impl<F: FnMut(f64, &[f64])> Sink for Callback<F> {
    fn record(&mut self, t: f64, y: &[f64]) -> Result<(), RhsError> {
        (self.f)(t, y);
        self.last = Some(t);
        Ok(())
    }
    fn last_time(&self) -> Option<f64> {
        self.last
    }
    fn record_failed(&mut self, t: f64, y: &[f64]) {
        let _ = self.record(t, y);
    }
}
