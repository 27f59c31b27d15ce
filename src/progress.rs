//! The progress bar of `bgc run` on stderr, for runs that take more than a
//! moment.

use bg_runtime::SolverOptions;

/// A progress bar on stderr for runs that take more than a moment, shown
/// only when stderr is a terminal (and not with `--quiet`).
pub struct ProgressBar {
    done: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl ProgressBar {
    pub fn start(opts: &mut SolverOptions, quiet: bool) -> ProgressBar {
        use std::io::IsTerminal;
        let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        if quiet || !std::io::stderr().is_terminal() {
            return ProgressBar { done, thread: None };
        }
        let progress = bg_runtime::Progress::new();
        progress.set(opts.t_start);
        opts.progress = Some(progress.clone());
        let (t0, t1) = (opts.t_start, opts.t_end);
        let flag = done.clone();
        let thread = std::thread::spawn(move || {
            use std::sync::atomic::Ordering;
            // nothing for runs that finish within half a second
            for _ in 0..10 {
                std::thread::sleep(std::time::Duration::from_millis(50));
                if flag.load(Ordering::Relaxed) {
                    return;
                }
            }
            let started = std::time::Instant::now();
            while !flag.load(Ordering::Relaxed) {
                let t = progress.get();
                let frac = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
                let width = 30;
                let filled = (frac * width as f64) as usize;
                eprint!(
                    "\r[{}{}] {:5.1}%  t = {t:.4e} s  ({:.1} s)",
                    "=".repeat(filled),
                    " ".repeat(width - filled),
                    100.0 * frac,
                    started.elapsed().as_secs_f64() + 0.5
                );
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
            eprint!("\r{}\r", " ".repeat(72));
        });
        ProgressBar {
            done,
            thread: Some(thread),
        }
    }

    pub fn finish(self) {
        self.done.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread {
            let _ = t.join();
        }
    }
}
