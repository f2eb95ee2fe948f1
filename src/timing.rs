//! Wall time per pass, summarised at the end of a run like Phantom's timing table.

use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pass {
    Tree,
    Density,
    Force,
    Gravity,
    Sinks,
    Integrate,
    Output,
    /// The exchanges between ranks (src/ranks.rs), with the waits for the slowest rank;
    /// shown only for runs on several ranks.
    Exchange,
}

pub const PASSES: [(Pass, &str); 8] = [
    (Pass::Tree, "tree"),
    (Pass::Density, "density"),
    (Pass::Force, "force"),
    (Pass::Gravity, "gravity"),
    (Pass::Sinks, "sinks"),
    (Pass::Integrate, "integrate"),
    (Pass::Output, "output"),
    (Pass::Exchange, "exchange"),
];

/// `f`'s result and its own wall seconds (for work run beside other work, see
/// [`Timers::stop_shared`]).
pub fn timed<R>(f: impl FnOnce() -> R) -> (R, f64) {
    let t = Instant::now();
    let r = f();
    (r, t.elapsed().as_secs_f64())
}

/// Exclusive wall time per pass: a pass timed inside another (the derivatives inside a step,
/// accretion inside the integration) pauses the outer one, so every second is counted once
/// and the shares add up to the wall time of what was timed.
#[derive(Clone, Debug, Default)]
pub struct Timers {
    secs: [f64; 8],
    /// The open timings, innermost last: seconds already counted to each, and since when it
    /// has been running.
    open: Vec<(f64, Option<Instant>)>,
}

impl Timers {
    /// Start timing a stretch of work; the pass it counts to is named at [`Timers::stop`].
    pub fn start(&mut self) {
        let now = Instant::now();
        if let Some((acc, since)) = self.open.last_mut()
            && let Some(t) = since.take()
        {
            *acc += now.duration_since(t).as_secs_f64();
        }
        self.open.push((0.0, Some(now)));
    }
    /// End the innermost open timing and count its own seconds (not those of timings nested
    /// in it) to pass `p`; the enclosing one runs on.
    pub fn stop(&mut self, p: Pass) {
        let now = Instant::now();
        if let Some((acc, since)) = self.open.pop() {
            let run = since.map_or(0.0, |t| now.duration_since(t).as_secs_f64());
            self.secs[p as usize] += acc + run;
        }
        if let Some((_, since)) = self.open.last_mut() {
            *since = Some(now);
        }
    }
    /// [`Timers::stop`] for work of two passes run side by side: the wall time is shared
    /// between them in proportion to each one's own seconds, so the shares still add up to
    /// the wall time.
    pub fn stop_shared(&mut self, parts: [(Pass, f64); 2]) {
        let now = Instant::now();
        if let Some((acc, since)) = self.open.pop() {
            let wall = acc + since.map_or(0.0, |t| now.duration_since(t).as_secs_f64());
            let own = parts[0].1 + parts[1].1;
            for (p, s) in parts {
                let w = if own > 0.0 { s / own } else { 0.5 };
                self.secs[p as usize] += wall * w;
            }
        }
        if let Some((_, since)) = self.open.last_mut() {
            *since = Some(now);
        }
    }
    pub fn get(&self, p: Pass) -> f64 {
        self.secs[p as usize]
    }
    /// The summary table, with each pass's share of `total` wall seconds.
    pub fn table(&self, total: f64) -> String {
        let mut s = String::from("pass          wall [s]   share\n");
        for (p, name) in PASSES {
            let t = self.get(p);
            if p == Pass::Exchange && t == 0.0 {
                continue;
            }
            s += &format!(
                "{name:<12} {t:>9.3}  {:>5.1}%\n",
                100.0 * t / total.max(1e-300)
            );
        }
        let other = (total - self.secs.iter().sum::<f64>()).max(0.0);
        s += &format!(
            "{:<12} {other:>9.3}  {:>5.1}%\n",
            "other",
            100.0 * other / total.max(1e-300)
        );
        s += &format!("{:<12} {total:>9.3}  100.0%", "total");
        s
    }
}

/// Seconds as `1h02m03s`, `4m05s` or `6s`.
pub fn hms(secs: f64) -> String {
    let s = secs.round() as u64;
    let (h, m, s) = (s / 3600, (s / 60) % 60, s % 60);
    if h > 0 {
        format!("{h}h{m:02}m{s:02}s")
    } else if m > 0 {
        format!("{m}m{s:02}s")
    } else {
        format!("{s}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn hms_format() {
        assert_eq!(hms(6.2), "6s");
        assert_eq!(hms(245.0), "4m05s");
        assert_eq!(hms(3723.0), "1h02m03s");
    }

    #[test]
    fn nested_timings_are_counted_once() {
        let mut t = Timers::default();
        let wall = Instant::now();
        t.start();
        std::thread::sleep(Duration::from_millis(30));
        t.start();
        std::thread::sleep(Duration::from_millis(60));
        t.stop(Pass::Density);
        std::thread::sleep(Duration::from_millis(30));
        t.stop(Pass::Integrate);
        let wall = wall.elapsed().as_secs_f64();
        let (d, i) = (t.get(Pass::Density), t.get(Pass::Integrate));
        assert!((0.06..0.085).contains(&d), "inner {d}");
        assert!((0.06..0.085).contains(&i), "outer without the inner {i}");
        assert!(d + i <= wall + 1e-9, "{d} + {i} > {wall}");
    }
}
