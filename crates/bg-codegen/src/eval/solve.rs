//! Solving the Newton blocks at each evaluation: loading the registers, scalar and coupled iterations.

use super::*;

impl Compiled {
    #[inline]
    pub(super) fn load(&self, r: &mut [f64], t: f64, y: &[f64]) {
        r[..self.n].copy_from_slice(&y[..self.n]);
        r[self.time_reg as usize] = t;
    }

    pub(super) fn solve_newton(&self, r: &mut [f64], t: f64) -> Result<(), RhsError> {
        if !self.coupled.is_empty() {
            for &b in &self.order {
                match b {
                    BlockRef::Scalar(i) => self.solve_scalar(&self.newton[i], r, t)?,
                    BlockRef::Coupled(i) => self.solve_coupled(&self.coupled[i], r, t)?,
                }
            }
            return Ok(());
        }
        for b in &self.newton {
            self.solve_scalar(b, r, t)?;
        }
        Ok(())
    }

    /// One coupled block by [`newton::coupled`], as the generated code solves it.
    pub(super) fn solve_coupled(
        &self,
        b: &CoupledProg,
        r: &mut [f64],
        t: f64,
    ) -> Result<(), RhsError> {
        run(&b.pre, r, &self.tables);
        let m = b.z.len();
        // the iterate and the scratch on the stack for small blocks (this
        // runs at every evaluation), on the heap beyond
        const SMALL: usize = 8;
        let (mut z_small, mut w_small) = ([0.0; SMALL], [0.0; 2 * SMALL * SMALL + 4 * SMALL]);
        let (mut z_heap, mut w_heap) = (Vec::new(), Vec::new());
        let (z, work): (&mut [f64], &mut [f64]) = if m <= SMALL {
            (&mut z_small[..m], &mut w_small[..2 * m * m + 4 * m])
        } else {
            z_heap.resize(m, 0.0);
            w_heap.resize(2 * m * m + 4 * m, 0.0);
            (&mut z_heap, &mut w_heap)
        };
        for (zi, &g) in z.iter_mut().zip(&b.guess) {
            *zi = r[g as usize];
        }
        let result = newton::coupled(z, work, |z, res, jac| {
            for (&zr, &v) in b.z.iter().zip(z) {
                r[zr as usize] = v;
            }
            run(&b.iter, r, &self.tables);
            for (x, &k) in res.iter_mut().zip(&b.res) {
                *x = r[k as usize];
            }
            for (x, &k) in jac.iter_mut().zip(&b.jac) {
                *x = r[k as usize];
            }
        });
        result.map_err(|norm| {
            let z: Vec<String> = z.iter().map(|v| format!("{v:e}")).collect();
            RhsError::Recoverable(format!(
                "Newton iteration for the coupled loop ({}) did not converge at t = {t}: ‖R‖ = {norm:e} at z = [{}]",
                b.names,
                z.join(", ")
            ))
        })
    }

    /// One scalar block by [`newton::scalar`], as the generated code solves
    /// it: the iterate and the values depending on it are left in `r`.
    pub(super) fn solve_scalar(
        &self,
        b: &NewtonProg,
        r: &mut [f64],
        t: f64,
    ) -> Result<(), RhsError> {
        run(&b.pre, r, &self.tables);
        let (zr, rr, dr) = (b.z as usize, b.res as usize, b.dres as usize);
        let guess = r[b.guess as usize];
        let solved = newton::scalar(guess, |z| {
            r[zr] = z;
            run(&b.iter, r, &self.tables);
            (r[rr], r[dr])
        });
        match solved {
            Ok(_) => Ok(()),
            Err([z, res, dres]) => Err(RhsError::Recoverable(format!(
                "Newton iteration for {} did not converge at t = {t}: |R| = {res:e} at z = {z:e}, dR/dz = {dres:e}",
                b.name
            ))),
        }
    }
}
