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
}

pub const PASSES: [(Pass, &str); 7] = [
    (Pass::Tree, "tree"),
    (Pass::Density, "density"),
    (Pass::Force, "force"),
    (Pass::Gravity, "gravity"),
    (Pass::Sinks, "sinks"),
    (Pass::Integrate, "integrate"),
    (Pass::Output, "output"),
];

#[derive(Clone, Debug, Default)]
pub struct Timers {
    secs: [f64; 7],
}

impl Timers {
    pub fn start(&self) -> Instant {
        Instant::now()
    }
    pub fn stop(&mut self, p: Pass, t: Instant) {
        self.secs[p as usize] += t.elapsed().as_secs_f64();
    }
    pub fn get(&self, p: Pass) -> f64 {
        self.secs[p as usize]
    }
    /// The summary table, with each pass's share of `total` wall seconds.
    pub fn table(&self, total: f64) -> String {
        let mut s = String::from("pass          wall [s]   share\n");
        for (p, name) in PASSES {
            let t = self.get(p);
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
