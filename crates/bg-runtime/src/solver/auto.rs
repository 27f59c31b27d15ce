//! [`Method::Auto`]: when Tsit5 hands over to BDF and back, and Tsit5's last points BDF starts from.

use super::bdf::Bdf;
use super::stiffness::spectral_radius;
use super::work::{Attempt, Work};
use super::Method;
use crate::model::Model;

/// [`Method::Auto`]: positive stiffness tests in a row (one every
/// [`STIFF_TEST_EVERY`](super::STIFF_TEST_EVERY) steps) before Tsit5 hands over to BDF.
const AUTO_STIFF_TESTS: usize = 3;
/// [`Method::Auto`]: Tsit5's points kept for BDF's start (order one less).
const AUTO_HIST: usize = 5;
/// [`Method::Auto`]: `h·ρ` of a stable Tsit5 step (its real stability
/// limit is about 3.5), from which BDF's estimate of Tsit5's step comes.
const AUTO_H_RHO: f64 = 3.0;
/// [`Method::Auto`]: BDF hands back when its step is below this share of
/// Tsit5's stable step (a Tsit5 step costs about 1.4 BDF steps on the
/// paper's models), on [`AUTO_BACK_STEPS`] steps in a row.
const AUTO_BACK: f64 = 0.7;
const AUTO_BACK_STEPS: usize = 5;
/// [`Method::Auto`]: steps with one method before the next switch (on H1,
/// which switches most, 10 took 5 % more instructions at equal error, 30
/// and 40 more still).
const AUTO_MIN_STEPS: usize = 20;
/// [`Method::Auto`]: with a dense Jacobian, Tsit5 hands over to BDF only
/// when `h·ρ(J)` at the switch is at least this (ρ by power iteration):
/// the stiffness test's estimate is a quotient of two stages, which a
/// badly scaled or non-normal model can make too high.
const AUTO_CONFIRM_H_RHO: f64 = 1.0;

/// [`Method::Auto`]: Tsit5's last [`AUTO_HIST`] points `(t, y)`, a ring
/// whose vectors are allocated once and reused.
struct History {
    t: [f64; AUTO_HIST],
    y: Vec<f64>,
    n: usize,
    /// Slot of the newest point.
    head: usize,
    len: usize,
}

impl History {
    fn new(n: usize) -> Self {
        History {
            t: [0.0; AUTO_HIST],
            y: vec![0.0; AUTO_HIST * n],
            n,
            head: 0,
            len: 0,
        }
    }

    fn clear(&mut self) {
        self.len = 0;
    }

    fn len(&self) -> usize {
        self.len
    }

    /// A newest point; the oldest goes when the ring is full.
    fn push_front(&mut self, t: f64, y: &[f64]) {
        self.head = (self.head + AUTO_HIST - 1) % AUTO_HIST;
        self.len = (self.len + 1).min(AUTO_HIST);
        self.t[self.head] = t;
        self.y[self.head * self.n..(self.head + 1) * self.n].copy_from_slice(&y[..self.n]);
    }

    /// The `k`-th newest point (0: the newest).
    fn get(&self, k: usize) -> (f64, &[f64]) {
        let s = (self.head + k) % AUTO_HIST;
        (self.t[s], &self.y[s * self.n..(s + 1) * self.n])
    }
}

/// [`Method::Auto`]'s state across steps: Tsit5's last points, newest
/// first (BDF's start), the run of positive stiffness tests, BDF's
/// estimate of Tsit5's stable step (0: none yet), the run of BDF steps
/// below it, and the steps since the last switch.
pub(super) struct Switching {
    hist: History,
    stiff_run: usize,
    back_run: usize,
    since_switch: usize,
    h_explicit: f64,
    /// The Jacobian was evaluated at the switch to BDF (dense).
    jac_ready: bool,
}

impl Switching {
    /// `n` states (0 when the method is not [`Method::Auto`]: nothing kept).
    pub(super) fn new(n: usize) -> Self {
        Switching {
            hist: History::new(n),
            stiff_run: 0,
            back_run: 0,
            since_switch: 0,
            h_explicit: 0.0,
            jac_ready: false,
        }
    }

    fn clear_runs(&mut self) {
        (self.stiff_run, self.back_run, self.since_switch) = (0, 0, 0);
    }

    /// Every segment starts explicit, at `(t, y)`.
    pub(super) fn start_segment(&mut self, t: f64, y: &[f64]) {
        self.hist.clear();
        self.hist.push_front(t, y);
        self.clear_runs();
    }

    /// After a BDF attempt that evaluated a dense Jacobian: Tsit5's stable
    /// step from its spectral radius.
    pub(super) fn jacobian_seen(&mut self, jac: &[f64], n: usize) {
        self.h_explicit = AUTO_H_RHO / spectral_radius(jac, n);
    }

    /// After an accepted step of size `h` that ended at `(t, y)` with
    /// `f0 = f(t, y)`: the method to switch to, if any.
    pub(super) fn after_step<M: Model + ?Sized>(
        &mut self,
        wk: &mut Work<'_, M>,
        method: &Method,
        t: f64,
        y: &[f64],
        f0: &[f64],
        h: f64,
    ) -> Option<Method> {
        let mut switch = None;
        self.since_switch += 1;
        if *method == Method::Tsit5 {
            self.hist.push_front(t, y);
            if wk.test_stiff {
                self.stiff_run = if wk.stiff { self.stiff_run + 1 } else { 0 };
            }
            if self.stiff_run >= AUTO_STIFF_TESTS
                && self.since_switch >= AUTO_MIN_STEPS
                && self.hist.len() >= 2
            {
                switch = Some(Method::Bdf);
                self.jac_ready = false;
                // with a dense Jacobian: confirm on its spectral radius
                // (the test's estimate can be high), and BDF's first step
                // uses this Jacobian
                if wk.dense_jac() {
                    if let Ok(Attempt::Done(_)) = wk.jacobian(t, y, f0) {
                        let rho = spectral_radius(&wk.jac, wk.n);
                        if h * rho >= AUTO_CONFIRM_H_RHO {
                            self.jac_ready = true;
                            self.h_explicit = AUTO_H_RHO / rho;
                        } else {
                            switch = None;
                            self.stiff_run = 0;
                        }
                    }
                }
            }
        } else {
            self.back_run = if h < AUTO_BACK * self.h_explicit {
                self.back_run + 1
            } else {
                0
            };
            if self.back_run >= AUTO_BACK_STEPS && self.since_switch >= AUTO_MIN_STEPS {
                switch = Some(Method::Tsit5);
            }
        }
        switch
    }

    /// Hand over to BDF (`f0` is `f(t, y)`, Tsit5's last stage): it starts
    /// from Tsit5's points at its last step size `h`.
    pub(super) fn hand_to_bdf(&mut self, bdf: &mut Bdf, h: f64) {
        self.clear_runs();
        let mut pts = [(0.0, &[][..]); AUTO_HIST];
        for (k, p) in pts.iter_mut().enumerate().take(self.hist.len()) {
            *p = self.hist.get(k);
        }
        bdf.start_from(&pts[..self.hist.len()], h);
        if self.jac_ready {
            bdf.jacobian_given();
        }
    }

    /// Hand back to Tsit5 at `(t, y)`.
    pub(super) fn hand_back_to_tsit5(&mut self, t: f64, y: &[f64]) {
        self.clear_runs();
        self.hist.clear();
        self.hist.push_front(t, y);
    }
}
