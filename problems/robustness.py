"""Monte Carlo robustness: the laws designed on the nominal model, flown on perturbed truth models (beyond the paper).

Question: the paper designs every law on one model. How often does each law still do its job when the
atmosphere, the aerodynamic coefficients, the tether and the vehicle are not what the design assumed,
and which uncertainty breaks it?

Setup: every law is designed on the NOMINAL model (faithful Table 1 preset, n = 1) exactly as its own
study designs it, and is fixed; only the truth model varies. Station keeping (problems/station_keeping.py):
aerodynamic and reaction LQR (Bryson weights, tether bounds / 4), two orbits, truth with the study's
perturbations (rotating atmosphere, i = 23.5 deg) on top of the drawn parameters, verdict the study's
damping verdict. Maneuver 1 (problems/constraint_ablation.py: +1 deg theta_1 and phi_1 in 2000 s,
aerodynamic control +-10 deg): the terminal LQ law saturated, the OCP plan (limits and eps >= 0, solved
once on the nominal model per worker, cached) flown with its TVLQR replay feedback (designed on the
nominal model along the plan), and the pre-stabilised MPC (its prediction model nominal). Every run
starts from the nominal equilibrium plus a drawn initial impulse.

Uncertainties (:data:`UNCERTAINTIES`, drawn by one seeded numpy Generator in :func:`draw_samples`; the
same samples for every controller, each case carries its drawn values): see each entry's ``doc``.

`success` of a sample: station keeping, the station-keeping study's verdict (transient damped to <= 10 %
of its first orbit within two orbits, attitude excursion <= 45 deg); maneuver, the ablation's rule
(finished, within its limits and, for the laws that claim it, eps >= 0, and a final miss within 10 % of
the change on theta_1 and phi_1; the ablation's extra OCP cost check is not applied, the truth has no
prediction to match). Writes ``results/robustness/`` (summary.json, table.md, miss_cdf.png, success_vs_parameter.png).
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the sibling studies whose designs this one reuses

import constraint_ablation as ablation  # noqa: E402
import station_keeping as sk  # noqa: E402

from tether_ocp import ActuatorLimits, StateFeedback, TimeVaryingFeedback, build_model, find_equilibrium, paper_1994, simulate  # noqa: E402
from tether_ocp.atmosphere import USStandardAtmosphere1976  # noqa: E402
from tether_ocp.metrics import constraint_metrics  # noqa: E402
from tether_ocp.ocp import solve_ocp  # noqa: E402
from tether_ocp.paper_data import PAPER_IMPULSE  # noqa: E402
from tether_ocp.params import paper_equilibrium_altitude_m  # noqa: E402
from tether_ocp.perturbations import PAPER_STATION_KEEPING  # noqa: E402
from tether_ocp.studies import Summary, SweepOptions, main  # noqa: E402
from tether_ocp.sweep import failed_cases, run_cases  # noqa: E402

NAME, VERSION = "robustness", 4
MANEUVER, CONTROL = "maneuver_1", "aero_10deg"
#: controller -> (kind, control, claims eps >= 0)
CONTROLLERS = {"SK aero LQR": ("sk", "aero", False), "SK reaction LQR": ("sk", "thrust", False),
               "M1 LQ saturated": ("lq", "aero", False), "M1 OCP + TVLQR": ("ocp", "aero", True), "M1 MPC": ("mpc", "aero", True)}


@dataclass(frozen=True)
class Uncertainty:
    """One uncertain quantity: ``kind`` "lognormal" (factor exp(N(0, ln(1 + a)))), "uniform" (on [a, b]) or "angle" (uniform on [0, 2 pi))."""

    name: str
    kind: str
    a: float
    b: float
    unit: str
    doc: str
    title: str = ""  # a short title for the figure panel


UNCERTAINTIES = (
    Uncertainty("density_factor", "lognormal", 0.30, 0.0, "-", "atmospheric density x factor, log-normal, +-30 % at 1 sigma "
                "(the thermosphere's variation over a solar cycle)", title="Atmospheric density scale"),
    Uncertainty("scale_height_factor", "uniform", 0.90, 1.10, "-", "local density scale height x factor (+-10 %): "
                "rho(h) = rho(h0) (rho_US76(h) / rho_US76(h0))^(1/factor), h0 the paper's equilibrium altitude", title="Density scale height"),
    Uncertainty("Cm_alpha", "uniform", -0.5, -0.04, "1/rad", "pitch stiffness, between Table 1's -0.5 and the -0.04 that Table 2 implies", title="Pitch stiffness C_m_alpha"),
    Uncertainty("lift_slope_factor", "uniform", 0.80, 1.20, "-", "lift and side-force slopes Cz_alpha, Cy_beta x factor (+-20 %)", title="Lift and side-force slopes"),
    Uncertainty("drag_factor", "uniform", 0.80, 1.20, "-", "vehicle drag coefficient CD x factor (+-20 %)", title="Vehicle drag coefficient"),
    Uncertainty("EA_factor", "uniform", 0.90, 1.10, "-", "tether axial stiffness EA x factor (+-10 %)", title="Tether axial stiffness EA"),
    Uncertainty("mass_factor", "uniform", 0.95, 1.05, "-", "vehicle mass x factor (+-5 %)", title="Vehicle mass"),
    Uncertainty("inertia_factor", "uniform", 0.95, 1.05, "-", "vehicle inertias Ixx, Iyy, Izz x factor (+-5 %)", title="Vehicle inertias"),
    Uncertainty("impulse_size", "uniform", 0.5, 1.5, "-", "initial impulse x the paper's (theta_1, phi_1 rates 1e-4 rad/s, q, r 0.01 rad/s)", title="Initial impulse size"),
    Uncertainty("impulse_tether_dir", "angle", 0.0, 0.0, "rad", "direction of the (theta_1_dot, phi_1_dot) impulse (the paper's: pi/4)", title="Direction of the tether-rate impulse"),
    Uncertainty("impulse_body_dir", "angle", 0.0, 0.0, "rad", "direction of the (q, r) impulse (the paper's: pi/4)", title="Direction of the body-rate impulse"),
)


@dataclass(frozen=True)
class Config:
    seed: int = 20261217
    n_samples: int = 200  # per controller (the same samples for each)
    # the OCP + TVLQR law flies the first `ocp_samples` of them (all, by default: its closed loop, integrated by Adams,
    # costs ~6 s a sample, 2.6x less than by BDF at the same cost to 6 digits; the OCP itself is solved once per worker)
    ocp_samples: int = 200
    controllers: tuple[str, ...] = tuple(CONTROLLERS)
    uncertainties: tuple[Uncertainty, ...] = UNCERTAINTIES
    orbits: float = 2.0  # station keeping
    sk_dt_output: float = 10.0
    N: int = 100  # OCP intervals
    ocp_integrator: str = "radau"  # the OCP's discretization: the ablation's (constraint_ablation.Config)
    ocp_degree: int = 3
    ocp_substeps: int = 2
    ocp_max_iter: int = 300
    mpc_dt: float = 2.0
    mpc_blocks: int = 30
    mpc_terminal_scale: float = 2.0  # the ablation's MPC: terminal weight 2 x S_f (see constraint_ablation.Config)
    mpc_target_scale: float = 5.0  # and 5 x more on the target states (constraint_ablation.Config)
    dt_output: float = 5.0
    maneuver_impulse_scale: float = 0.01  # maneuver 1 starts from this share of the drawn impulse (the full one drifts theta_1 by ~10 deg in 2000 s)


QUICK = Config(n_samples=10, controllers=("SK aero LQR", "SK reaction LQR"), orbits=0.25, sk_dt_output=20.0)  # ~10 s; the maneuver laws take 1.5-7 s a sample


@dataclass(frozen=True)
class Case:
    """One controller on one truth model: the drawn values (name, value) pairs and the knobs the law uses."""

    controller: str
    sample: int
    values: tuple[tuple[str, float], ...]
    orbits: float
    sk_dt_output: float
    N: int
    ocp_integrator: str
    ocp_degree: int
    ocp_substeps: int
    ocp_max_iter: int
    mpc_dt: float
    mpc_blocks: int
    mpc_terminal_scale: float
    mpc_target_scale: float
    dt_output: float
    maneuver_impulse_scale: float


def draw_samples(cfg: Config) -> list[dict[str, float]]:
    """The sample list: `cfg.n_samples` dicts name -> value, from ``numpy.random.default_rng(cfg.seed)``, sample by sample."""
    rng = np.random.default_rng(cfg.seed)
    out = []
    for _ in range(cfg.n_samples):
        d = {}
        for u in cfg.uncertainties:
            if u.kind == "lognormal":
                d[u.name] = float(np.exp(rng.normal(0.0, np.log1p(u.a))))
            elif u.kind == "uniform":
                d[u.name] = float(rng.uniform(u.a, u.b))
            elif u.kind == "angle":
                d[u.name] = float(rng.uniform(0.0, 2 * np.pi))
            else:
                raise ValueError(f"uncertainty {u.name!r}: unknown kind {u.kind!r}")
        out.append(d)
    return out


def study_cases(cfg: Config) -> list[Case]:
    knobs = {k: getattr(cfg, k) for k in ("orbits", "sk_dt_output", "N", "ocp_integrator", "ocp_degree", "ocp_substeps", "ocp_max_iter",
                                          "mpc_dt", "mpc_blocks", "mpc_terminal_scale", "mpc_target_scale", "dt_output", "maneuver_impulse_scale")}
    samples = draw_samples(cfg)
    # sample-major: a run cut short has the same samples done for every controller
    return [Case(c, i, tuple(s.items()), **knobs) for i, s in enumerate(samples) for c in cfg.controllers
            if CONTROLLERS[c][0] != "ocp" or i < cfg.ocp_samples]


@dataclass(frozen=True)
class ScaledAtmosphere(USStandardAtmosphere1976):
    """The US Standard Atmosphere 1976 with its density x `density_scale` and its local scale height x `height_factor` about `h0`.

    ``rho(h) = density_scale * rho_US76(h0) * (rho_US76(h) / rho_US76(h0)) ** (1 / height_factor)``: the
    standard one at factors 1, and at `h0` the density is scaled by `density_scale` whatever `height_factor`.
    """

    h0: float = 0.0
    height_factor: float = 1.0

    def _log_shape(self, log_rho, log_rho0):
        return log_rho0 + (log_rho - log_rho0) / self.height_factor

    def density_expr(self, h):
        base = USStandardAtmosphere1976()
        return self.density_scale * ca.exp(self._log_shape(ca.log(base.density_expr(h)), float(np.log(base.density(self.h0)))))

    def density(self, h):
        base = USStandardAtmosphere1976()
        out = self.density_scale * np.exp(self._log_shape(np.log(np.asarray(base.density(h), dtype=float)), np.log(base.density(self.h0))))
        return float(out) if np.ndim(out) == 0 else out

    def describe(self) -> str:
        return f"US Standard Atmosphere 1976 (x{self.density_scale:.3g}, scale height x{self.height_factor:.3g} about {self.h0 / 1e3:.1f} km)"


def truth_params(base, v: dict):
    """`base` with the drawn parameter values `v` applied (the impulse entries are not parameters)."""
    a, veh = base.aero, base.vehicle
    atm = ScaledAtmosphere(density_scale=v["density_factor"], h0=paper_equilibrium_altitude_m(base.orbit), height_factor=v["scale_height_factor"])
    return base.replace(atmosphere=atm, aero__Cm_alpha=v["Cm_alpha"], aero__Cz_alpha=a.Cz_alpha * v["lift_slope_factor"],
                        aero__Cy_beta=a.Cy_beta * v["lift_slope_factor"], aero__CD=a.CD * v["drag_factor"],
                        tether__EA=base.tether.EA * v["EA_factor"], vehicle__mass=veh.mass * v["mass_factor"],
                        vehicle__Ixx=veh.Ixx * v["inertia_factor"], vehicle__Iyy=veh.Iyy * v["inertia_factor"],
                        vehicle__Izz=veh.Izz * v["inertia_factor"], name="robustness truth")


def initial_state(model, x_eq, v: dict, scale: float = 1.0) -> np.ndarray:
    """The nominal equilibrium plus the drawn impulse: the paper's magnitudes x size x `scale`, in the drawn directions."""
    s, a, b = v["impulse_size"] * scale, v["impulse_tether_dir"], v["impulse_body_dir"]
    w = np.hypot(PAPER_IMPULSE["theta1_dot"], PAPER_IMPULSE["phi1_dot"]) * s
    o = np.hypot(PAPER_IMPULSE["q"], PAPER_IMPULSE["r"]) * s
    return model.state(x_eq, theta_1_dot=w * np.cos(a), phi_1_dot=w * np.sin(a), q=o * np.cos(b), r=o * np.sin(b))


def case_record(case: Case) -> dict:
    """One controller on one drawn truth model: the closed loop, its metrics and the verdict."""
    kind, control, slack = CONTROLLERS[case.controller]
    v = dict(case.values)
    t0 = time.perf_counter()
    rec = {"controller": case.controller, "sample": case.sample, "values": v}
    rec.update(fly_sk(case, control, v) if kind == "sk" else fly_maneuver(case, kind, slack, v))
    rec["wall_time_s"] = time.perf_counter() - t0
    return rec


def fly_sk(case: Case, control: str, v: dict) -> dict:
    """Station keeping: the study's LQR on the nominal model, the truth with the study's perturbations and the drawn values."""
    params = paper_1994()
    model = build_model(params, 1, control, tether_mass="none")  # the paper's massless, drag-free tether, as in the studies
    eq = find_equilibrium(model)
    truth = build_model(PAPER_STATION_KEEPING.apply(truth_params(params, v)), 1, control, tether_mass="none")
    res = sk.design(model, eq, sk.Config().tether_weight, sk.Config().control_scale)[0]
    law = StateFeedback(res.K, eq.x, eq.u)
    T = case.orbits * params.orbit.period
    traj = simulate(truth, initial_state(model, eq.x, v), T, law, dt_output=case.sk_dt_output)
    forced = simulate(truth, eq.x, T, law, dt_output=case.sk_dt_output)
    finished = bool(traj.success and forced.success)
    rec = {"completed": finished, "message": traj.message if not traj.success else (forced.message if not forced.success else "")}
    if finished:
        ver = sk.verdict(traj, forced, params.orbit.period)
        du = traj.u_applied - eq.u
        rec.update(success=ver["damped_within_two_orbits"], miss=ver["worst_ratio_last_quarter_to_first_orbit"],
                   peak_attitude_deg=ver["peak_attitude_excursion_deg"], peak_u=peak_u(control, du),
                   min_eps_m=float(np.min(traj.x[:, model.idx_eps_all])), time_at_limit_s=None)  # ideal actuators, as in that study
        if not rec["success"]:
            rec["message"] = (f"transient ratio {rec['miss']:.3f} (allowed {sk.DAMPED_RATIO:g}), "
                              f"attitude excursion {rec['peak_attitude_deg']:.1f} deg")
    else:
        rec["success"] = False
    return rec


def peak_u(control: str, du) -> float:
    """The peak deflection (deg) or the peak thrust force (N)."""
    du = np.abs(np.asarray(du))
    return float(np.degrees(du.max())) if control == "aero" else float(du[:, :3].max())


@lru_cache(maxsize=2)
def ocp_law(N: int, integrator: str, degree: int, substeps: int, max_iter: int):
    """The ablation's "OCP limits+slack" plan on the nominal model and its TVLQR, once per worker: (law or None, solver info)."""
    s = ablation.setup(MANEUVER, CONTROL)
    knobs = ablation.Case(MANEUVER, CONTROL, "OCP limits+slack", 1.0, N, integrator, degree, substeps, max_iter, mpc_dt=0.0, mpc_blocks=0,
                           dt_output=0.0, mpc_terminal_scale=0.0, mpc_target_scale=0.0)  # the MPC knobs are not used
    spec = ablation.ocp_spec(s, knobs, ablation.ocp_constraints(s, True, True, False), warm=ablation.warm_start(s, knobs, True))
    res = solve_ocp(s.model, spec)
    info = {"success": res.success, "status": res.status, "message": res.message, "iterations": res.iterations}
    law = None
    if res.success:  # the ablation's law: the plan flown by its own inner loop at 1 s, then a TVLQR along it
        law, why = ablation.tracking_law(s, res, s.limits)
        if law is None:
            info.update(success=False, message=why)
    return law, info


def fly_maneuver(case: Case, kind: str, slack: bool, v: dict) -> dict:
    """Maneuver 1 by the saturated terminal LQ law, the OCP plan with its TVLQR, or the MPC, on the drawn truth."""
    s = ablation.setup(MANEUVER, CONTROL)
    truth = build_model(truth_params(paper_1994(), v), 1, "aero", tether_mass="none")
    x0 = initial_state(s.model, s.eq.x, v, case.maneuver_impulse_scale)
    dt = min(case.dt_output, s.t_f / 100)
    solver = {"success": True, "message": ""}
    if kind == "lq":
        law = TimeVaryingFeedback.from_lq(ablation.terminal_lq(s), s.eq, limits=s.limits)
        traj = simulate(truth, x0, s.t_f, law, dt_output=dt)
    elif kind == "ocp":
        law, solver = ocp_law(case.N, case.ocp_integrator, case.ocp_degree, case.ocp_substeps, case.ocp_max_iter)
        traj = simulate(truth, x0, s.t_f, law, dt_output=dt, method="adams") if law is not None else None  # not stiff: inner loop
    else:
        traj, solver = fly_mpc(s, case, truth, x0)
    if traj is None or not traj.success or not solver["success"]:
        why = f"solver: {solver['message'] or solver.get('status')}" if not solver["success"] else f"simulation: {traj.message}"
        return {"completed": False, "success": False, "message": why}
    dx = traj.x - s.eq.x
    miss = {n: float(dx[-1, s.model.state_names.index(n)] - c) for n, c in s.changes.items()}
    cm = constraint_metrics(traj, s.limits.u_max)
    share = float(np.max(np.abs(traj.u_applied) / s.limits.u_max))
    why = [f"missed {n} by {np.degrees(m):+.3f} deg" for n, m in miss.items() if abs(m) > ablation.MISS_SHARE * abs(s.changes[n])]
    if share > 1 + ablation.CLAIM_TOL["limits"]:
        why.append(f"input at {share:.3f} of its limit")
    if slack and cm["min_eps_m"] < -ablation.CLAIM_TOL["eps_m"]:
        why.append(f"tether slack (min eps {cm['min_eps_m']:.2f} m)")
    return {"completed": True, "success": not why, "message": "; ".join(why) or "met: on target, within its claims",
            "miss": float(np.degrees(max(abs(m) for m in miss.values()))), "final_miss_deg": {n: float(np.degrees(m)) for n, m in miss.items()},
            "peak_u": peak_u("aero", traj.u_applied - s.eq.u), "min_eps_m": cm["min_eps_m"], "time_at_limit_s": cm["time_at_limit_s"],
            "peak_attitude_deg": float(np.degrees(np.max(np.abs(dx[:, [s.model.state_names.index(n) for n in ("Phi", "Theta", "Psi")]]))))}


def fly_mpc(s, case: Case, truth, x0):
    """The ablation's pre-stabilised MPC (limits and eps >= 0), predicting with the nominal model, flown on the truth."""
    mpc = ablation.mpc_law(s, case, s.limits, slack=True)
    traj = simulate(truth, x0, s.t_f, mpc, dt_output=min(case.dt_output, s.t_f / 100), limits=s.limits)
    bad = sum(not st.success for st in mpc.steps)
    return traj, {"success": bool(mpc.steps) and bad == 0, "message": f"{bad} of {len(mpc.steps)} QPs not solved" if bad else ""}


def run(cfg: Config = Config(), options: SweepOptions = SweepOptions()) -> Summary:
    started = time.perf_counter()
    cases = study_cases(cfg)
    sweep = run_cases(NAME, VERSION, case_record, cases, options, label=lambda c: f"{c.controller}, sample {c.sample}")
    recs = [r for r in sweep.records if "error_type" not in r]
    names = [u.name for u in cfg.uncertainties]
    per = {c: controller_stats([r for r in recs if r["controller"] == c], names) for c in cfg.controllers}
    record = {"config": asdict(cfg), "n_samples": cfg.n_samples, "n_samples_per_controller": {c: per[c].get("n", 0) for c in per},
              "success_rule": success_rule(), "controllers": per,
              "headline": headline(per), "cases": recs, **failed_cases(sweep)}
    return Summary(NAME, record, started=started, sweep=sweep.info)


def success_rule() -> dict:
    return {"station_keeping": f"station_keeping.verdict: transient ratio <= {sk.DAMPED_RATIO:g} and attitude <= {sk.MAX_ATTITUDE_DEG:g} deg; "
                               "miss = the transient ratio (last quarter over first orbit)",
            "maneuver": f"finished, |u| within the limits, eps >= 0 for OCP and MPC, final miss <= {ablation.MISS_SHARE:.0%} of the change on "
                        "theta_1 and phi_1; miss = the larger final miss, deg"}


def ranks(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    r = np.empty(x.size)
    r[np.argsort(x, kind="stable")] = np.arange(x.size)
    return r


def spearman(x, y) -> float | None:
    """Spearman's rank correlation (no tie correction; the draws are continuous), None when undefined."""
    if len(x) < 3:
        return None
    rx, ry = ranks(x), ranks(y)
    if np.std(rx) == 0 or np.std(ry) == 0:
        return None
    return float(np.corrcoef(rx, ry)[0, 1])


def decile_success(x, ok, n_bins: int = 10) -> dict:
    """Success rate in each decile of one parameter's drawn values (bin edges and rates)."""
    x, ok = np.asarray(x, dtype=float), np.asarray(ok, dtype=float)
    edges = np.quantile(x, np.linspace(0, 1, n_bins + 1))
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, n_bins - 1)
    rates = [float(ok[idx == k].mean()) if np.any(idx == k) else None for k in range(n_bins)]
    return {"edges": edges.tolist(), "success_rate": rates}


def pct(values, qs=(5, 50, 95)) -> dict | None:
    v = [x for x in values if x is not None]
    return {f"p{q}": float(np.percentile(v, q)) for q in qs} if v else None


def controller_stats(rs: list[dict], names: list[str]) -> dict:
    """Success probability, percentiles, the drivers of failure (rank correlations with the miss, success by decile)."""
    if not rs:
        return {"n": 0}
    ok = [bool(r["success"]) for r in rs]
    done = [r for r in rs if r.get("miss") is not None]
    stats = {"n": len(rs), "n_completed": sum(bool(r["completed"]) for r in rs), "p_success": float(np.mean(ok)),
             "miss": pct([r["miss"] for r in done]), "peak_u": pct([r["peak_u"] for r in done]),
             "peak_attitude_deg": pct([r["peak_attitude_deg"] for r in done]),
             "min_eps_m": float(min(r["min_eps_m"] for r in done)) if done else None,
             "time_at_limit_s": pct([r["time_at_limit_s"] for r in done]),
             "mean_wall_time_s": float(np.mean([r["wall_time_s"] for r in rs]))}
    # an unfinished run counts as the largest miss
    big = max([r["miss"] for r in done], default=0.0) * 10 + 1
    miss = [r["miss"] if r.get("miss") is not None else big for r in rs]
    stats["rank_correlation_with_miss"] = {n: spearman([r["values"][n] for r in rs], miss) for n in names}
    stats["success_by_decile"] = {n: decile_success([r["values"][n] for r in rs], ok) for n in names}
    spread = {n: max(v for v in d["success_rate"] if v is not None) - min(v for v in d["success_rate"] if v is not None)
              for n, d in stats["success_by_decile"].items()}
    corr = {n: abs(c) for n, c in stats["rank_correlation_with_miss"].items() if c is not None}
    stats["driver"] = max(corr, key=corr.get) if corr else None
    stats["largest_decile_spread"] = max(spread, key=spread.get) if spread else None
    return stats


def headline(per: dict) -> list[str]:
    out = []
    for c, s in per.items():
        if not s.get("n"):
            continue
        rc = s["rank_correlation_with_miss"].get(s["driver"]) if s["driver"] else None
        out.append(f"{c}: success in {s['p_success']:.0%} of {s['n']} truth models; the miss follows {s['driver']} most "
                   f"(rank correlation {rc:+.2f})" if rc is not None else f"{c}: success in {s['p_success']:.0%} of {s['n']} truth models")
    return out


def tables(summary: Summary) -> dict[str, str]:
    s = summary.record
    L = ["# Robustness (laws designed on the nominal faithful Table 1 model, n = 1; flown on perturbed truth models)", "",
         f"{s['n_samples']} samples per controller (seed {s['config']['seed']}; column n: the samples flown). Miss: station keeping, the transient ratio (last quarter "
         "over first orbit, success <= 0.1); maneuver 1, the larger final miss on theta_1, phi_1 (deg, success <= 0.1 deg). Peak u: deg "
         "(aero) or N (reaction). Driver: the parameter whose rank correlation with the miss is largest.", "",
         "| controller | n | success | miss p5 / p50 / p95 | peak u p50 / p95 | peak attitude p95 (deg) | min eps (m) | time at limit p50 (s) | "
         "driver (rank corr.) | s / case |", "|" + "---|" * 10]
    for c, st in s["controllers"].items():
        if not st.get("n"):
            continue
        f = (lambda d, ks: " / ".join(f"{d[k]:.3g}" for k in ks) if d else "-")
        d = st["driver"]
        drv = f"{d} ({st['rank_correlation_with_miss'][d]:+.2f})" if d else "-"
        tal = f"{st['time_at_limit_s']['p50']:.0f}" if st["time_at_limit_s"] else "-"
        L.append(f"| {c} | {st['n']} | {st['p_success']:.0%} | {f(st['miss'], ('p5', 'p50', 'p95'))} | {f(st['peak_u'], ('p50', 'p95'))} | "
                 f"{f(st['peak_attitude_deg'], ('p95',))} | {st['min_eps_m']:.3g} | {tal} | {drv} | {st['mean_wall_time_s']:.1f} |")
    L += ["", "## Rank correlation of the miss with each parameter", "", "| controller | " + " | ".join(u["name"] for u in s["config"]["uncertainties"]) + " |",
          "|" + "---|" * (1 + len(s["config"]["uncertainties"]))]
    for c, st in s["controllers"].items():
        if st.get("n"):
            L.append(f"| {c} | " + " | ".join("-" if v is None else f"{v:+.2f}" for v in st["rank_correlation_with_miss"].values()) + " |")
    L += ["", "## Uncertainties", ""] + [f"- `{u['name']}` ({u['kind']}): {u['doc']}" for u in s["config"]["uncertainties"]]
    return {"table.md": "\n".join(L) + "\n"}


def figures(summary: Summary):
    import matplotlib.pyplot as plt
    s = summary.record
    groups = [(g, xl, title, thr) for g, xl, title, thr in (
        ("sk", "transient ratio, last quarter / first orbit (-)", f"Station keeping ({s['config']['orbits']:g} orbits)", sk.DAMPED_RATIO),
        ("m1", r"final miss, max of $\theta_1$, $\phi_1$ [deg]", "Maneuver 1 (+1 deg in 2000 s)", 0.1))
        if any(c.lower().startswith(g) for c in s["controllers"])]
    fig, axes = plt.subplots(1, len(groups), figsize=(6 * len(groups), 4.8), squeeze=False)
    for ax, (g, xl, title, thr) in zip(axes[0], groups):
        for c in [c for c in s["controllers"] if c.lower().startswith(g)]:
            m = np.sort([r["miss"] for r in s["cases"] if r["controller"] == c and r.get("miss") is not None])
            if m.size:
                ax.step(m, np.arange(1, m.size + 1) / s["controllers"][c]["n"], where="post", label=f"{c} ({s['controllers'][c]['n']})")
        ax.axvline(thr, color="k", ls=":", label="success threshold")
        ax.set_xscale("log")
        ax.set(xlabel=xl, ylabel="share of samples with miss <= x (-)", title=f"{title}: empirical CDF of the miss", ylim=(0, 1.02))
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(0, -0.15), ncol=2)
    fig.suptitle(f"Robustness: up to {s['n_samples']} perturbed truth models per law (in the legend; designed on the nominal model)\n"
                 "runs that did not finish keep the CDF below 1", fontsize=11)
    fig.tight_layout()
    yield "miss_cdf.png", fig
    yield "success_vs_parameter.png", success_panel(s)


#: axis label and panel title of each uncertainty in the figures (words and symbols, not the config's keys)
AXIS_WORDS = {"density_factor": (r"density factor $k_\rho$", "Atmospheric density scale"),
              "scale_height_factor": (r"scale-height factor $k_H$", "Density scale height"),
              "Cm_alpha": (r"pitch stiffness $C_{m\alpha}$", r"Pitch stiffness $C_{m\alpha}$"),
              "lift_slope_factor": (r"lift-slope factor $k_{C_{z\alpha}}$", "Lift and side-force slopes"),
              "drag_factor": (r"drag factor $k_{C_D}$", "Vehicle drag coefficient"),
              "EA_factor": (r"stiffness factor $k_{EA}$", "Tether axial stiffness EA"),
              "mass_factor": (r"mass factor $k_m$", "Vehicle mass"), "inertia_factor": (r"inertia factor $k_I$", "Vehicle inertias"),
              "impulse_size": (r"impulse size $k_{imp}$", "Initial impulse size"),
              "impulse_tether_dir": (r"tether-rate direction $\psi_t$", "Direction of the tether-rate impulse"),
              "impulse_body_dir": (r"body-rate direction $\psi_b$", "Direction of the body-rate impulse")}


def success_panel(s: dict):
    import matplotlib.pyplot as plt
    us = s["config"]["uncertainties"]
    ncols = 4
    nrows = -(-len(us) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(16, 3.2 * nrows + 1.2), squeeze=False)
    for ax, u in zip(axes.flat, us):
        for c, st in s["controllers"].items():
            if st.get("n"):
                d = st["success_by_decile"][u["name"]]
                e = np.asarray(d["edges"])
                mid = 0.5 * (e[1:] + e[:-1])
                ax.plot(mid, [np.nan if v is None else v for v in d["success_rate"]], "o-", ms=3, label=c)
        label, title = AXIS_WORDS.get(u["name"], (u["name"], u["title"] or u["name"]))
        ax.set(xlabel=f"{label} [{u['unit']}]", ylabel="success rate in decile [-]", title=title, ylim=(-0.05, 1.05))
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(us):]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=9)
    fig.suptitle("Robustness: success rate against each uncertain parameter (per decile of its drawn values)")
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig


if __name__ == "__main__":
    main(NAME, run, Config(), QUICK, figures=figures, tables=tables)
