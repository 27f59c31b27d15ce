//! `bg_runtime::Model` for a compiled program: each trait method runs its segment.

use super::*;

impl Model for Compiled {
    fn name(&self) -> &str {
        &self.name
    }
    fn n_states(&self) -> usize {
        self.n
    }
    fn state_names(&self) -> Vec<String> {
        self.state_names.to_vec()
    }
    fn initial_state(&self, y: &mut [f64]) {
        let mut regs = self.regs.borrow_mut();
        let r = &mut regs[..];
        if !self.init.prog.is_empty() {
            // initial values should be parameter-only; anything else is
            // evaluated at t = 0 with zero states
            r[..self.n].fill(0.0);
            r[self.time_reg as usize] = 0.0;
            run(&self.init.prog, r, &self.tables);
        }
        for (yi, &reg) in y.iter_mut().zip(&self.init.out) {
            *yi = r[reg as usize];
        }
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        let r = self.run_at(t, y, &self.rhs.prog)?;
        for (d, &reg) in dy.iter_mut().zip(&self.rhs.out) {
            *d = r[reg as usize];
        }
        Ok(())
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) -> Result<bool, RhsError> {
        let Some((prog, entries)) = &self.jac else {
            return Ok(false);
        };
        let r = self.run_at(t, y, prog)?;
        let nn = self.n * self.n;
        jac[..nn].fill(0.0);
        for &(k, reg) in entries {
            jac[k] = r[reg as usize];
        }
        Ok(true)
    }
    fn jacobian_pattern(&self) -> Option<Vec<(usize, usize)>> {
        let n = self.n;
        match &self.jac {
            Some((_, entries)) => Some(entries.iter().map(|&(k, _)| (k / n, k % n)).collect()),
            None => self.pattern.clone(),
        }
    }
    fn jacobian_values(&self, t: f64, y: &[f64], vals: &mut [f64]) -> Result<bool, RhsError> {
        let Some((prog, entries)) = &self.jac else {
            return Ok(false);
        };
        let r = self.run_at(t, y, prog)?;
        for (v, &(_, reg)) in vals.iter_mut().zip(entries) {
            *v = r[reg as usize];
        }
        Ok(true)
    }
    fn time_derivative(&self, t: f64, y: &[f64], dfdt: &mut [f64]) -> Result<bool, RhsError> {
        let Some((prog, entries)) = &self.dfdt else {
            return Ok(false);
        };
        dfdt.fill(0.0);
        if entries.is_empty() {
            return Ok(true);
        }
        let r = self.run_at(t, y, prog)?;
        for &(i, reg) in entries {
            if let Some(d) = dfdt.get_mut(i) {
                *d = r[reg as usize];
            }
        }
        Ok(true)
    }
    fn output_names(&self) -> Vec<String> {
        self.output_names.to_vec()
    }
    fn outputs(&self, t: f64, y: &[f64], out: &mut [f64]) -> Result<(), RhsError> {
        let r = self.run_at(t, y, &self.outputs.prog)?;
        for (o, &reg) in out.iter_mut().zip(&self.outputs.out) {
            *o = r[reg as usize];
        }
        Ok(())
    }
    fn discontinuities(&self) -> Vec<f64> {
        let r = self.regs.borrow();
        let mut v: Vec<f64> = self
            .disc
            .iter()
            .map(|&k| r[k as usize])
            .filter(|x| x.is_finite())
            .collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    }
    fn energy(&self, t: f64, y: &[f64]) -> Option<Energy> {
        let seg = self.energy.as_ref()?;
        let r = self.run_at(t, y, &seg.prog).ok()?;
        Some(Energy {
            stored: r[seg.out[0] as usize],
            supplied: r[seg.out[1] as usize],
            dissipated: r[seg.out[2] as usize],
        })
    }
}

impl Compiled {
    /// The registers after loading `t` and `y`, solving the Newton blocks
    /// and running `prog` (a segment's program): what every evaluation of
    /// the model begins with.
    fn run_at(
        &self,
        t: f64,
        y: &[f64],
        prog: &[Instr],
    ) -> Result<std::cell::RefMut<'_, Vec<f64>>, RhsError> {
        let mut regs = self.regs.borrow_mut();
        self.load(&mut regs[..], t, y);
        self.solve_newton(&mut regs[..], t)?;
        run(prog, &mut regs[..], &self.tables);
        Ok(regs)
    }
}
