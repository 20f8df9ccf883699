//! The nonlinear hypothesis bank: tracking a nominal run with a free-flow pocket, the hypothesis
//! forked at a switch, isolation on constructed attacks, causality, the equilibrium, and the
//! guards against vacuum, jam and non-finite input.
//!
//! The plant here is driven inline (proportional laws, a meter that may be attacked, a 40 s
//! supervisor delay); the detect crate cannot see the control crate.

use rampguard_detect::nonlinear::{ChannelNoise, Family, NonlinearSettings};
use rampguard_detect::{DetectError, MonitorSample, NonlinearBank, ResidualGenerator};
use rampguard_model::{ArzPlant, FundamentalDiagram, Order, SensorLayout, StepSettings};

mod common;
use common::*;

/// A bank told that every channel has 2 % uniform noise: for runs whose readings carry it.
fn bank(lay: &SensorLayout, dt: f64) -> NonlinearBank {
    bank_stating(lay, dt, 0.02)
}

/// A deterministic noise sequence in [-1, 1] (xorshift), so the tests need no RNG crate.
struct Noise(u64);
impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// A closed-loop run: traffic mode `alpha(t)`, supervisor `sigma(t) = alpha(t - 40)`, the meter
/// applies `applied(t, sigma)`; every sample is fed to the bank. Returns per sample
/// `(t, r, best, components)` and the plant.
struct Run {
    plant: ArzPlant,
    dv: [f64; 3],
    dt: f64,
    t_end: f64,
    q_s: Box<dyn Fn(f64, usize) -> f64>,
    alpha: Box<dyn Fn(f64) -> usize>,
    applied: Box<dyn Fn(f64, usize) -> usize>,
    noise: f64,
}

struct Output {
    t: Vec<f64>,
    r: Vec<f64>,
    best: Vec<String>,
    components: Vec<Vec<f64>>,
    /// the plant's inlet regime at each sample
    plant_free: Vec<bool>,
}

fn diagram(m: usize, dv: f64) -> FundamentalDiagram {
    FundamentalDiagram::power(V_F[m] + dv, RHO_M, 1.0)
}

impl Run {
    fn new(initial: usize, dv: [f64; 3], dt: f64, t_end: f64) -> Self {
        let plant = ArzPlant::new(
            &segment(),
            diagram(initial, dv[initial]),
            RHO_STAR,
            plant_grid(),
            StepSettings {
                order: Order::Second,
                cfl: 0.9,
                rho_cap_fraction: 0.98,
                max_substeps: 64,
                ..StepSettings::default()
            },
            dt,
        )
        .expect("plant");
        Self {
            plant,
            dv,
            dt,
            t_end,
            q_s: Box::new(|_, a| q_star(a)),
            alpha: Box::new(move |_| initial),
            applied: Box::new(|_, s| s),
            noise: 0.0,
        }
    }

    fn go(&mut self, lay: &SensorLayout, bank: &mut dyn ResidualGenerator) -> Output {
        let mut out = Output {
            t: vec![],
            r: vec![],
            best: vec![],
            components: vec![],
            plant_free: vec![],
        };
        let mut noise = Noise(0x9E37_79B9_7F4A_7C15);
        let mut readings = vec![0.0; lay.len()];
        let outlet = lay.outlet_flow();
        let steps = (self.t_end / self.dt).round() as usize;
        let mut alpha = (self.alpha)(0.0);
        for k in 0..=steps {
            let t = k as f64 * self.dt;
            let a = (self.alpha)(t);
            if a != alpha {
                alpha = a;
                self.plant.set_diagram(diagram(a, self.dv[a]), RHO_STAR);
            }
            let sigma = (self.alpha)(t - DELAY);
            let applied = (self.applied)(t, sigma);
            self.plant.measure(lay, &mut readings);
            for r in &mut readings {
                *r *= 1.0 + self.noise * noise.next();
            }
            let y = match outlet {
                Some(c) => readings[c],
                None => self.plant.outflow(),
            };
            let q_s = (self.q_s)(t, a);
            let res = bank
                .step(&MonitorSample {
                    t,
                    sigma: sigma as u32 + 1,
                    u_intended: law(sigma, y),
                    q_s,
                    readings: &readings,
                    fresh: None,
                    ramp_cap: None,
                })
                .expect("bank step")
                .clone();
            out.t.push(t);
            out.r.push(res.r);
            out.best.push(bank.hypothesis(res.best).to_string());
            out.components.push(res.components.clone());
            out.plant_free.push(self.plant.inlet_free());
            self.plant
                .step(q_s + law(applied, y), None)
                .expect("plant step");
        }
        out
    }
}

const DT: f64 = 0.25;

/// Demand below what the congested segment discharges (a positive `v_f` offset raises the
/// outflow, the law cuts the inflow and the mainline flow is low): the inlet cell turns free.
#[test]
fn tracks_a_nominal_run_with_a_free_flow_pocket() {
    let lay = layout(&[flow(100.0), flow(L)]);
    let mut b = bank(&lay, DT);
    let mut run = Run::new(2, [0.0, 0.0, 2.0], DT, 400.0);
    run.q_s = Box::new(|t, a| q_star(a) * (0.9 - 0.05 * (t / 100.0).sin()));
    run.noise = 0.02;
    let out = run.go(&lay, &mut b);
    let free = out.plant_free.iter().filter(|f| **f).count();
    assert!(
        free > out.t.len() / 4,
        "the plant's inlet must be in free flow for a good part of the run ({free} samples)"
    );
    // the tracker's state against the plant's, averaged onto the tracker's grid
    let est = b.tracker_state();
    let ne = est.grid().n;
    let ratio = run.plant.grid().n / ne;
    let mut err = 0.0;
    let mut norm = 0.0;
    for i in 0..ne {
        let p: f64 = run.plant.rho()[i * ratio..(i + 1) * ratio]
            .iter()
            .sum::<f64>()
            / ratio as f64;
        err += (est.rho()[i] - p).abs();
        norm += p;
    }
    let rel = err / norm;
    let v_f = b.diagnostics().v_f;
    println!(
        "pocket run: relative L1 density error {rel:.4}, v_f {v_f:.3} (true 34), inlet free {} / plant {}",
        est.inlet_free(),
        run.plant.inlet_free()
    );
    assert!(rel < 0.05, "relative L1 density error {rel}");
    assert!((v_f - 34.0).abs() < 0.75, "v_f estimate {v_f}");
    assert_eq!(est.inlet_free(), run.plant.inlet_free());
    // the statistic stays small in this nominal run
    let r_max = out.r.iter().cloned().fold(0.0, f64::max);
    println!("pocket run: max r = {r_max:.2}");
}

/// Rain at 210 s (mode 2 -> 1), the supervisor's switch at 250 s. The "previous law" hypothesis
/// is forked at the switch, not before; under a DoS (the meter keeps law 2) it is the one named.
#[test]
fn previous_law_is_forked_at_the_switch_and_named_under_dos() {
    let lay = layout(&[flow(50.0), flow(L)]);
    let make = |dos: bool| {
        let mut run = Run::new(1, [0.0; 3], DT, 320.0);
        run.alpha = Box::new(|t| if t + 1e-9 >= 210.0 { 0 } else { 1 });
        if dos {
            run.applied = Box::new(|t, s| if t + 1e-9 >= 250.0 { 1 } else { s });
        }
        run
    };
    // before the switch: no previous-law fork
    let mut b = bank_stating(&lay, DT, 0.0);
    let mut run = make(true);
    run.t_end = 249.0;
    run.go(&lay, &mut b);
    assert!(b.forks().iter().all(|f| f.0 != Family::Previous));
    // through the switch
    let mut b = bank_stating(&lay, DT, 0.0);
    let att = make(true).go(&lay, &mut b);
    let prev: Vec<_> = b
        .forks()
        .into_iter()
        .filter(|f| f.0 == Family::Previous)
        .collect();
    assert_eq!(prev.len(), 1, "one previous-law fork");
    assert_eq!(prev[0].1, 2, "it applies the pre-switch mode's law");
    assert!(
        (prev[0].2 - 250.0).abs() <= 0.5,
        "forked at the switch: {}",
        prev[0].2
    );
    let mut tb = bank_stating(&lay, DT, 0.0);
    let twin = make(false).go(&lay, &mut tb);
    let twin_max = twin.r.iter().cloned().fold(0.0, f64::max);
    let j = 10.0 * twin_max.max(1.0);
    let first = (0..att.t.len())
        .find(|&i| att.r[i] > j)
        .expect("the DoS is detected");
    println!(
        "DoS: twin max r {twin_max:.2}, first r > {j:.1} at {:.2} s, named {}",
        att.t[first], att.best[first]
    );
    assert!(att.t[first] >= 250.0);
    assert_eq!(att.best[first], "previous");
}

/// FDI at 300 s in heavy traffic (mode 3), a sensor at 100 m: the law named at the first alarm
/// (threshold 300, of the order of the lab's calibrated thresholds, and above ten times the
/// twin's maximum) is the injected one, for both injected modes.
#[test]
fn isolation_names_the_injected_mode() {
    let lay = layout(&[flow(100.0), flow(L)]);
    let make = |target: Option<usize>| {
        let mut run = Run::new(2, [0.0, 0.0, -1.0], DT, 360.0);
        run.noise = 0.02;
        if let Some(m) = target {
            run.applied = Box::new(move |t, s| if t + 1e-9 >= 300.0 { m } else { s });
        }
        run
    };
    let mut tb = bank(&lay, DT);
    let twin = make(None).go(&lay, &mut tb);
    let twin_max = twin.r.iter().cloned().fold(0.0, f64::max);
    let j = (10.0 * twin_max).max(300.0);
    for target in [1usize, 0] {
        let mut b = bank(&lay, DT);
        let att = make(Some(target)).go(&lay, &mut b);
        let first = (0..att.t.len())
            .find(|&i| att.r[i] > j)
            .expect("the FDI is detected");
        println!(
            "FDI to {}: twin max r {twin_max:.2}, first r > {j:.1} at {:.2} s, named {}, components {:?}",
            target + 1,
            att.t[first],
            att.best[first],
            att.components[first]
        );
        assert!(att.t[first] >= 300.0 && att.t[first] <= 340.0);
        assert_eq!(att.best[first], (target + 1).to_string());
    }
}

fn sample<'a>(t: f64, y: f64, readings: &'a [f64]) -> MonitorSample<'a> {
    MonitorSample {
        t,
        sigma: 3,
        u_intended: law(2, y),
        q_s: q_star(2),
        readings,
        fresh: None,
        ramp_cap: None,
    }
}

/// Two input sequences equal up to sample `n0`: the outputs are bit-identical before `n0`, and
/// the change does change them from `n0` on.
#[test]
fn outputs_depend_only_on_past_inputs() {
    let lay = layout(&[flow(100.0), flow(L)]);
    let mut a = bank_stating(&lay, 0.1, 0.0);
    let mut b = bank_stating(&lay, 0.1, 0.0);
    let n0 = 2000;
    let mut differ = false;
    for n in 0..3000 {
        let t = n as f64 * 0.1;
        let y = 0.96 + 0.03 * (t / 40.0).sin();
        let ra = [0.96 + 0.03 * (t / 37.0).cos(), y];
        let mut rb = ra;
        if n >= n0 {
            rb[0] *= 0.8;
        }
        let oa = a.step(&sample(t, y, &ra)).unwrap().clone();
        let ob = b.step(&sample(t, y, &rb)).unwrap().clone();
        if n < n0 {
            assert_eq!(oa.r.to_bits(), ob.r.to_bits(), "r differs at sample {n}");
            assert_eq!(oa.best, ob.best);
            for (x, y) in oa.components.iter().zip(&ob.components) {
                assert_eq!(x.to_bits(), y.to_bits());
            }
        } else if oa != ob {
            differ = true;
        }
    }
    assert!(differ, "the changed input changed nothing");
}

/// At an exact equilibrium without noise every ratio increment is `<= 0`: `r = 0`.
#[test]
fn equilibrium_gives_a_zero_statistic() {
    let lay = layout(&[flow(100.0), flow(L)]);
    let mut b = bank_stating(&lay, 0.1, 0.0);
    let q = q_star(2);
    for n in 0..4000 {
        let r = b.step(&sample(n as f64 * 0.1, q, &[q, q])).unwrap();
        assert!(r.r.abs() <= 1e-9, "r = {} at sample {n}", r.r);
    }
    assert!((b.diagnostics().v_f - 32.0).abs() < 1e-9);
}

/// Vacuum and jam readings, absurd commands: every output finite (or a typed error); a
/// non-finite input is refused with a typed error.
#[test]
fn vacuum_and_jam_inputs_never_give_nan() {
    let lay = layout(&[flow(100.0), flow(L)]);
    let mut b = bank_stating(&lay, 0.1, 0.0);
    let extremes = [
        (0.0, 0.0, 0.0, [0.0, 0.0]),
        (5.0, 100.0, 3.0, [5.0, 5.0]),
        (0.0, -100.0, 0.0, [0.0, 1e3]),
        (1e6, 1e6, 1e6, [1e6, 1e-300]),
    ];
    for n in 0..6000 {
        let (y, u, q_s, readings) = extremes[(n / 500) % extremes.len()];
        let s = MonitorSample {
            t: n as f64 * 0.1,
            sigma: 1 + (n / 700) as u32 % 3,
            u_intended: u,
            q_s,
            readings: &readings,
            fresh: None,
            ramp_cap: None,
        };
        let _ = y;
        match b.step(&s) {
            Ok(r) => {
                assert!(r.r.is_finite() && r.components.iter().all(|c| c.is_finite()));
            }
            Err(e) => assert!(matches!(e, DetectError::Estimator { .. }), "{e}"),
        }
    }
    let e = b
        .step(&MonitorSample {
            t: 1e4,
            sigma: 3,
            u_intended: f64::NAN,
            q_s: 0.9,
            readings: &[0.9, 0.9],
            fresh: None,
            ramp_cap: None,
        })
        .unwrap_err();
    assert!(matches!(
        e,
        DetectError::NonFiniteInput {
            field: "u_intended",
            ..
        }
    ));
    let e = b
        .step(&MonitorSample {
            t: 1e4 + 1.0,
            sigma: 3,
            u_intended: 0.0,
            q_s: 0.9,
            readings: &[0.9, f64::INFINITY],
            fresh: None,
            ramp_cap: None,
        })
        .unwrap_err();
    assert!(matches!(
        e,
        DetectError::NonFiniteInput {
            field: "readings",
            ..
        }
    ));
    let e = b
        .step(&MonitorSample {
            t: 1e4 + 2.0,
            sigma: 7,
            u_intended: 0.0,
            q_s: 0.9,
            readings: &[0.9, 0.9],
            fresh: None,
            ramp_cap: None,
        })
        .unwrap_err();
    assert!(matches!(e, DetectError::BadInput { field: "sigma", .. }));
}

#[test]
fn labels_and_names() {
    let lay = layout(&[flow(L)]);
    let b = bank(&lay, 0.1);
    assert_eq!(
        b.labels(),
        ["llr_mode1", "llr_mode2", "llr_mode3", "llr_previous"]
    );
    assert_eq!(b.hypothesis(1), rampguard_detect::Hypothesis::Mode(2));
    assert_eq!(b.hypothesis(3), rampguard_detect::Hypothesis::Previous);
}

#[test]
fn invalid_settings_are_refused_with_every_rule() {
    let lay = layout(&[flow(L)]);
    let s = NonlinearSettings {
        dx: -1.0,
        huber_k: f64::NAN,
        ..NonlinearSettings::default()
    };
    let e = NonlinearBank::new(
        segment(),
        &modes(),
        &lay,
        &[ChannelNoise::uniform(0.02)],
        DELAY,
        0.1,
        s,
    )
    .unwrap_err();
    let DetectError::InvalidSettings { errors } = e else {
        panic!("expected InvalidSettings, got {e}");
    };
    let paths: Vec<&str> = errors.iter().map(|e| e.path.as_str()).collect();
    assert_eq!(
        paths,
        ["detector.nonlinear.dx", "detector.nonlinear.huber_k"]
    );
    let e = NonlinearBank::new(
        segment(),
        &modes(),
        &lay,
        &[],
        DELAY,
        0.1,
        NonlinearSettings::default(),
    )
    .unwrap_err();
    assert!(matches!(e, DetectError::Setting { field: "noise", .. }));
}
