//! The claims of docs/results.md judged on one random run ([`Outcome`]), and their
//! distribution over many ([`ClaimStats`]).
//!
//! A claim applies to the runs of its case (claims 1 and 2 to every run: the USV laws do not
//! depend on the UAV's case), and holds on a run when (thresholds as the page states them):
//!
//! * `1`: the worst USV settles below 0.05 m within 3 s, its steady-state max is at most
//!   1e-3 m, and it never rises back to 0.05 m after first dropping below (`rebound_m`);
//! * `2` (saturation off only): the worst USV settles below 0.05 m at all; the settle
//!   times are also given per band of the largest initial error, to show whether they grow;
//! * `3` (Case 1): no sample with |e_k| >= p_k or |eps_k| >= p_k, no guard clip, no
//!   re-anchor, and every axis below p_inf,k from T_f on;
//! * `4` (Case 1): |rhohat_z - rho_z| <= [`RHO_TOLERANCE`] at the end (the true rho is the
//!   draw's), chat_z and dhat_z finite and within +-[`ESTIMATE_BOUND_N`];
//! * `5a` (Case 2): the UAV leaves the funnel (some |e_k| >= p_k, or a guard clip);
//! * `5b` (Case 3): it stays inside (no |e_k| >= p_k) and chatters: the vertical force's
//!   total variation from 2 s on exceeds [`CHATTER_TV_N`].
//!
//! A run with any non-finite value fails every claim that applies to it.
//!
//! Each claim has a settle time (the time its criterion is about: the USVs' 0.05 m for 1
//! and 2, the slowest UAV axis below p_inf for the others) and one figure (named in
//! `figure.name`), given as percentiles over the runs.

use serde::Serialize;

use super::Outcome;

/// Claim 1's settle bound (s).
pub const CLAIM1_SETTLE_S: f64 = 3.0;
/// Claim 1's steady-state bound (m).
pub const CLAIM1_STEADY_M: f64 = 1e-3;
/// The USV arrival threshold of claims 1 and 2 (m).
pub const USV_THRESHOLD_M: f64 = 0.05;
/// Claim 4: largest |rhohat_z - rho_z| that counts as "near".
pub const RHO_TOLERANCE: f64 = 0.05;
/// Claim 4: bound of |chat_z| and |dhat_z| (N), five times the largest bias drawn.
pub const ESTIMATE_BOUND_N: f64 = 1.0;
/// Claim 5b: vertical force total variation (N, t >= 2 s) that counts as chattering
/// (Case 1 in the paper scenario: 0.08 N; Case 3: 3203-4267 N).
pub const CHATTER_TV_N: f64 = 100.0;
/// Band width of claim 2's settle times per initial error (m).
pub const INITIAL_ERROR_BAND_M: f64 = 5.0;

/// The claims in the order of docs/results.md.
pub const CLAIMS: [&str; 6] = ["1", "2", "3", "4", "5a", "5b"];

/// One claim on one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    pub holds: bool,
    pub settle_s: Option<f64>,
    pub figure: f64,
}

/// What the claim says, its settle time and its figure, for the JSON.
pub fn describe(claim: &str) -> (&'static str, &'static str, &'static str) {
    match claim {
        "1" => (
            "every USV below 0.05 m within 3 s, steady state <= 1e-3 m, no rebound to 0.05 m",
            "worst USV below 0.05 m",
            "usv_steady_state_max_m",
        ),
        "2" => (
            "saturation off: the worst USV settles below 0.05 m (bounded settle time)",
            "worst USV below 0.05 m",
            "max_initial_error_m",
        ),
        "3" => (
            "Case 1: e and eps strictly inside the funnel, no clip or re-anchor, at p_inf by T_f",
            "slowest UAV axis below p_inf",
            "uav_max_ratio_e",
        ),
        "4" => (
            "Case 1: |rhohat_z - rho_z| <= 0.05, chat_z and dhat_z within +-1 N",
            "slowest UAV axis below p_inf",
            "rho_z_error",
        ),
        "5a" => (
            "Case 2: the UAV leaves the funnel",
            "slowest UAV axis below p_inf",
            "uav_min_altitude_m",
        ),
        "5b" => (
            "Case 3: inside the funnel, with vertical force chattering (TV > 100 N)",
            "slowest UAV axis below p_inf",
            "uav_force_tv_z_n",
        ),
        _ => ("", "", ""),
    }
}

fn uav_settle(o: &Outcome) -> Option<f64> {
    o.uav_settle_s
        .iter()
        .try_fold(0.0f64, |acc, s| s.map(|v| acc.max(v)))
}

/// `claim` on `o`, `None` when it does not apply to the run.
pub fn judge(claim: &str, o: &Outcome) -> Option<Verdict> {
    let ok = !o.nonfinite;
    let v = |holds: bool, settle_s: Option<f64>, figure: f64| {
        Some(Verdict {
            holds: ok && holds,
            settle_s,
            figure,
        })
    };
    match claim {
        "1" => {
            let settled = o.usv_settle_s.is_some_and(|s| s <= CLAIM1_SETTLE_S);
            let steady = o.usv_steady_max_m.is_some_and(|m| m <= CLAIM1_STEADY_M);
            let steady_fig = o.usv_steady_max_m.unwrap_or(f64::NAN);
            v(
                settled && steady && o.usv_rebound_m < USV_THRESHOLD_M,
                o.usv_settle_s,
                steady_fig,
            )
        }
        "2" if !o.saturation => v(
            o.usv_settle_s.is_some(),
            o.usv_settle_s,
            o.max_initial_error_m,
        ),
        "3" if o.case == 1 => {
            let inside = o.samples_e_outside == 0
                && o.samples_eps_outside == 0
                && o.clips == 0
                && o.reanchors == 0;
            let settle = uav_settle(o);
            let in_time = settle.is_some_and(|s| s <= o.t_f + 1e-9);
            v(inside && in_time, settle, o.max_ratio_e)
        }
        "4" if o.case == 1 => {
            let err = o.rho_hat_z - o.rho_z;
            let bounded = [o.c_hat_z, o.d_hat_z]
                .iter()
                .all(|x| x.is_finite() && x.abs() <= ESTIMATE_BOUND_N);
            v(err.abs() <= RHO_TOLERANCE && bounded, uav_settle(o), err)
        }
        "5a" if o.case == 2 => v(
            o.samples_e_outside > 0 || o.clips > 0,
            uav_settle(o),
            o.min_altitude_m,
        ),
        "5b" if o.case == 3 => v(
            o.samples_e_outside == 0 && o.force_tv_z_n > CHATTER_TV_N,
            uav_settle(o),
            o.force_tv_z_n,
        ),
        _ => None,
    }
}

/// p50 / p90 / p99 / max of a sample (nearest rank), `count` values.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Percentiles {
    pub count: usize,
    pub p50: Option<f64>,
    pub p90: Option<f64>,
    pub p99: Option<f64>,
    pub max: Option<f64>,
}

impl Percentiles {
    /// Of the finite values of `values` (NaN dropped).
    pub fn of(values: impl Iterator<Item = f64>) -> Self {
        let mut v: Vec<f64> = values.filter(|x| !x.is_nan()).collect();
        v.sort_by(f64::total_cmp);
        let rank = |p: f64| -> Option<f64> {
            if v.is_empty() {
                return None;
            }
            let k = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len());
            Some(v[k - 1])
        };
        Self {
            count: v.len(),
            p50: rank(0.50),
            p90: rank(0.90),
            p99: rank(0.99),
            max: v.last().copied(),
        }
    }
}

/// A claim's settle times: the percentiles over the runs that settled, and how many did not.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SettleStats {
    pub what: &'static str,
    pub not_settled: usize,
    #[serde(flatten)]
    pub percentiles: Percentiles,
}

/// A claim's figure over the runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FigureStats {
    pub name: &'static str,
    #[serde(flatten)]
    pub percentiles: Percentiles,
}

/// One of the worst runs of a claim, rerunnable alone.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorstRun {
    pub index: u64,
    pub seed: u64,
    pub case: u8,
    pub saturation: bool,
    pub holds: bool,
    pub settle_s: Option<f64>,
    pub figure: f64,
    pub rerun: String,
}

/// Claim 2's settle times in one band of the largest initial error.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Band {
    pub initial_error_m: [f64; 2],
    pub runs: usize,
    pub not_settled: usize,
    #[serde(flatten)]
    pub percentiles: Percentiles,
}

/// One claim over the runs it applies to.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClaimStats {
    pub claim: &'static str,
    pub runs: usize,
    pub holds: usize,
    /// holds / runs (null when no run applies).
    pub fraction: Option<f64>,
    pub settle_s: SettleStats,
    pub figure: FigureStats,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub settle_by_initial_error: Vec<Band>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub worst: Vec<WorstRun>,
}

/// Orders runs worst first: failing before holding, unsettled before settled, later settle
/// first, larger |figure| first, then by index (a total, deterministic order).
fn worse(a: &(&Outcome, Verdict), b: &(&Outcome, Verdict)) -> std::cmp::Ordering {
    let (oa, va) = a;
    let (ob, vb) = b;
    va.holds
        .cmp(&vb.holds)
        .then_with(|| {
            let s = |v: &Verdict| v.settle_s.unwrap_or(f64::INFINITY);
            s(vb).total_cmp(&s(va))
        })
        .then_with(|| vb.figure.abs().total_cmp(&va.figure.abs()))
        .then_with(|| oa.index.cmp(&ob.index))
}

/// `claim` over `outcomes`, with its `worst` runs (rerun commands from `rerun`).
pub fn stats(
    claim: &str,
    outcomes: &[Outcome],
    worst: usize,
    rerun: &dyn Fn(&Outcome) -> String,
) -> ClaimStats {
    let (text, settle_what, figure_name) = describe(claim);
    let judged: Vec<(&Outcome, Verdict)> = outcomes
        .iter()
        .filter_map(|o| judge(claim, o).map(|v| (o, v)))
        .collect();
    let runs = judged.len();
    let holds = judged.iter().filter(|(_, v)| v.holds).count();
    let settle = Percentiles::of(judged.iter().filter_map(|(_, v)| v.settle_s));
    let not_settled = runs - settle.count;
    let figure = Percentiles::of(judged.iter().map(|(_, v)| v.figure));
    let bands = if claim == "2" {
        let top = crate::draw::MAX_INITIAL_ERROR_M;
        let n = (top / INITIAL_ERROR_BAND_M).ceil() as usize;
        (0..n)
            .map(|b| {
                let lo = b as f64 * INITIAL_ERROR_BAND_M;
                let hi = lo + INITIAL_ERROR_BAND_M;
                let last = b + 1 == n;
                let in_band: Vec<&Verdict> = judged
                    .iter()
                    .filter(|(o, _)| {
                        let e = o.max_initial_error_m;
                        e >= lo && (e < hi || last)
                    })
                    .map(|(_, v)| v)
                    .collect();
                let p = Percentiles::of(in_band.iter().filter_map(|v| v.settle_s));
                Band {
                    initial_error_m: [lo, hi],
                    runs: in_band.len(),
                    not_settled: in_band.len() - p.count,
                    percentiles: p,
                }
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut ranked = judged.clone();
    ranked.sort_by(worse);
    let worst = ranked
        .iter()
        .take(worst)
        .map(|(o, v)| WorstRun {
            index: o.index,
            seed: o.seed,
            case: o.case,
            saturation: o.saturation,
            holds: v.holds,
            settle_s: v.settle_s,
            figure: v.figure,
            rerun: rerun(o),
        })
        .collect();
    ClaimStats {
        claim: text,
        runs,
        holds,
        fraction: (runs > 0).then(|| holds as f64 / runs as f64),
        settle_s: SettleStats {
            what: settle_what,
            not_settled,
            percentiles: settle,
        },
        figure: FigureStats {
            name: figure_name,
            percentiles: figure,
        },
        settle_by_initial_error: bands,
        worst,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let p = Percentiles::of((1..=100).map(f64::from));
        assert_eq!(p.count, 100);
        assert_eq!(p.p50, Some(50.0));
        assert_eq!(p.p90, Some(90.0));
        assert_eq!(p.p99, Some(99.0));
        assert_eq!(p.max, Some(100.0));
        let one = Percentiles::of([f64::NAN, 3.0].into_iter());
        assert_eq!((one.count, one.p50, one.max), (1, Some(3.0), Some(3.0)));
        assert_eq!(Percentiles::of(std::iter::empty()).p50, None);
    }

    fn outcome() -> Outcome {
        Outcome {
            index: 0,
            seed: 1,
            case: 1,
            saturation: false,
            max_initial_error_m: 10.0,
            rho_z: 0.8,
            t_f: 3.0,
            nonfinite: false,
            usv_settle_s: Some(1.5),
            usv_steady_max_m: Some(1e-5),
            usv_rebound_m: 1e-4,
            uav_settle_s: [Some(2.0), Some(2.5), Some(0.0)],
            samples_e_outside: 0,
            samples_eps_outside: 0,
            clips: 0,
            reanchors: 0,
            max_ratio_e: 0.9,
            rho_hat_z: 0.82,
            c_hat_z: -0.1,
            d_hat_z: -0.2,
            min_altitude_m: 4.9,
            force_tv_z_n: 0.1,
        }
    }

    #[test]
    fn claims_hold_and_fail_on_their_criteria() {
        let o = outcome();
        for c in ["1", "2", "3", "4"] {
            assert!(judge(c, &o).is_some_and(|v| v.holds), "claim {c}");
        }
        assert_eq!(judge("5a", &o), None);
        assert_eq!(judge("3", &o).and_then(|v| v.settle_s), Some(2.5));
        let late = Outcome {
            usv_settle_s: Some(3.5),
            ..outcome()
        };
        assert!(!judge("1", &late).unwrap().holds);
        assert!(judge("2", &late).unwrap().holds);
        let sat = Outcome {
            saturation: true,
            ..outcome()
        };
        assert_eq!(judge("2", &sat), None);
        let reanchored = Outcome {
            reanchors: 1,
            ..outcome()
        };
        assert!(!judge("3", &reanchored).unwrap().holds);
        let off = Outcome {
            rho_hat_z: 0.9,
            ..outcome()
        };
        assert!(!judge("4", &off).unwrap().holds);
        let nan = Outcome {
            nonfinite: true,
            ..outcome()
        };
        assert!(!judge("1", &nan).unwrap().holds);
        let case3 = Outcome {
            case: 3,
            force_tv_z_n: 500.0,
            ..outcome()
        };
        assert!(judge("5b", &case3).unwrap().holds);
    }

    #[test]
    fn worst_runs_fail_first() {
        let good = outcome();
        let bad = Outcome {
            index: 1,
            seed: 9,
            usv_settle_s: None,
            ..outcome()
        };
        let s = stats("1", &[good, bad], 1, &|o| format!("seed {}", o.seed));
        assert_eq!((s.runs, s.holds, s.fraction), (2, 1, Some(0.5)));
        assert_eq!(s.settle_s.not_settled, 1);
        assert_eq!(s.worst.len(), 1);
        assert_eq!(s.worst[0].seed, 9);
        assert_eq!(s.worst[0].rerun, "seed 9");
    }
}
