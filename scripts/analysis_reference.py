#!/usr/bin/env python3
"""Independent reference values for tests/analysis_*.rs (mpmath at 40 digits, scipy).

Writes tests/data/analysis_reference.json. Nothing here calls the Rust code: the
transfer functions, the pole, the relaxation estimate (beta, eta by scipy least_squares on
the same stated objective), the integral I(c,t) (mpmath hyp1f1 of the *untransformed*
1F1(eta; eta+1; c t), i.e. not the Kummer form the Rust code uses) and the step-like
responses (mpmath.quad of the convolution integrals Eq. 22-a/22-b) are computed afresh.

Run:  /work/main/.venv/bin/python scripts/analysis_reference.py
      /work/main/.venv/bin/python scripts/analysis_reference.py --fit-cr   (only
      tests/data/analysis_fit_cr.json: linearised standard deviations of the fit)
      /work/main/.venv/bin/python scripts/analysis_reference.py --other-bushings   (only
      tests/data/analysis_estimate_other.json: the estimate for alpha = 0.075 and 0.3)
"""
import json
import os

import mpmath as mp
import numpy as np
from scipy.optimize import least_squares

mp.mp.dps = 40
HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "tests", "data", "analysis_reference.json")

P = dict(m=0.44, k1=2.4e6, k2=1.6e6, c1=2.4e5, c2=1.6e5, alpha1=0.15, alpha2=0.15)


def tf(p, s):
    s = mp.mpc(s)
    P1 = p["k1"] + p["c1"] * mp.power(s, p["alpha1"])
    P2 = p["k2"] + p["c2"] * mp.power(s, p["alpha2"])
    Z = p["m"] * s * s + P1 + P2
    return P1, P2, Z


def k12(p, s):
    P1, P2, Z = tf(p, s)
    return P1 * P2 / Z


def pole(p):
    Zf = lambda s: tf(p, s)[2]
    lam = mp.findroot(Zf, mp.mpc(-100, 3400))
    P1, P2, _ = tf(p, lam)
    dz = 2 * p["m"] * lam + p["alpha1"] * p["c1"] * mp.power(lam, p["alpha1"] - 1) + p["alpha2"] * p["c2"] * mp.power(lam, p["alpha2"] - 1)
    return lam, P1 * P2 / dz


def estimate(p, f_lo=0.1, f_hi=1000.0, n=200):
    lam, R = pole(p)
    k0 = p["k1"] * p["k2"] / (p["k1"] + p["k2"])
    kr0 = float(mp.re(k0 + 2 * R / lam))
    f = np.exp(np.linspace(np.log(f_lo), np.log(f_hi), n))
    w = 2 * np.pi * f
    lamc, Rc = complex(lam), complex(R)
    def Kv(s):
        return Rc / (s - lamc) + Rc.conjugate() / (s - lamc.conjugate())
    K = np.array([complex(k12(p, 1j * wi)) for wi in w])
    Kr = K - Kv(1j * w)
    lnkr = np.log(np.abs(Kr))
    def res(q):
        lb, eta = q
        return np.log(abs(kr0)) - 0.5 * eta * np.log1p((w / np.exp(lb)) ** 2) - lnkr
    best = None
    for lb in np.linspace(np.log(1e-3), np.log(1e7), 21):
        for eta in [0.02, 0.05, 0.1, 0.2, 0.4, 0.8, 1.5]:
            r = least_squares(res, [lb, eta], xtol=1e-15, ftol=1e-15, gtol=1e-15, bounds=([-50, 1e-6], [50, 10]))
            if best is None or r.cost < best.cost:
                best = r
    lb, eta = best.x
    beta = -np.exp(lb)
    h20 = (-beta) ** eta * kr0
    Kh = Kv(1j * w) + h20 / (1j * w - beta) ** eta
    eps = float(np.mean(np.abs(Kh - K) ** 2) / k0 ** 2)
    return dict(beta=float(beta), eta=float(eta), h20=float(h20), kr0=kr0, k0=k0, epsilon=eps,
                lambda_re=float(mp.re(lam)), lambda_im=float(mp.im(lam)),
                res_re=float(mp.re(R)), res_im=float(mp.im(R)),
                fit_rms_log_magnitude=float(np.sqrt(2 * best.cost / n)))


def I_scaled(eta, c, t):
    """e^{-max(c,0) t} int_0^t tau^(eta-1) e^(c tau) dtau = t^eta/eta 1F1(eta; eta+1; c t) e^{-max(c,0)t}."""
    eta, c, t = mp.mpf(eta), mp.mpf(c), mp.mpf(t)
    v = t ** eta / eta * mp.hyp1f1(eta, eta + 1, c * t)
    return v * mp.exp(-max(c, 0) * t)


def F_r(est, X, T, t):
    """Eq. 22-b by quadrature: h20 X/Gamma(eta) int_0^t tau^(eta-1) e^(beta tau)(1 - e^{-(t-tau)/T}) dtau,
    with tau = u^(1/eta) (removes the tau^(eta-1) singularity: (1/eta) int_0^{t^eta} g(u^(1/eta)) du)."""
    eta, beta, h20 = mp.mpf(est["eta"]), mp.mpf(est["beta"]), mp.mpf(est["h20"])
    X, T, t = mp.mpf(X), mp.mpf(T), mp.mpf(t)
    g = lambda tau: mp.exp(beta * tau) * (-mp.expm1(-(t - tau) / T))
    f = lambda u: g(u ** (1 / eta)) / eta
    pts = [mp.mpf(0)]
    for q in (t * mp.mpf("1e-6"), t * mp.mpf("1e-3"), mp.mpf("1e-3"), mp.mpf("0.1"), mp.mpf(1)):
        if pts[-1] < q < t:
            pts.append(q)
    for k in (60, 20, 5, 1):
        q = t - k * T
        if q > pts[-1]:
            pts.append(q)
    pts.append(t)
    return float(h20 * X / mp.gamma(eta) * mp.quad(f, [q ** eta for q in pts]))


def F_v(est, X, T, t):
    """Eq. 22-a closed form at 40 digits: 2 X Re{R[(e^{lt}-1)/l - (e^{lt}-e^{-t/T})/(l+1/T)]}."""
    lam = mp.mpc(est["lambda_re"], est["lambda_im"])
    R = mp.mpc(est["res_re"], est["res_im"])
    X, T, t = mp.mpf(X), mp.mpf(T), mp.mpf(t)
    v = (mp.exp(lam * t) - 1) / lam - (mp.exp(lam * t) - mp.exp(-t / T)) / (lam + 1 / T)
    return float(2 * X * mp.re(R * v))


def F_v_quad(est, X, T, t):
    lam = mp.mpc(est["lambda_re"], est["lambda_im"])
    R = mp.mpc(est["res_re"], est["res_im"])
    f = lambda tau: 2 * mp.re(R * mp.exp(lam * tau)) * (1 - mp.exp(-(t - tau) / T))
    n = int(t / 0.0009) + 2
    return float(X * mp.quad(f, mp.linspace(0, t, n)))


def h_r_exact(p, t):
    """Eq. 15 (corrected): -(1/pi) int_0^inf Im K12(l e^{i pi}) e^{-l t} dl."""
    def g(l):
        # upper side of the cut, s^a = l^a e^{i pi a} (mp.exp(1j*pi) may land below it)
        l = mp.mpf(l)
        P1 = p["k1"] + p["c1"] * l ** p["alpha1"] * mp.expjpi(p["alpha1"])
        P2 = p["k2"] + p["c2"] * l ** p["alpha2"] * mp.expjpi(p["alpha2"])
        return mp.im(P1 * P2 / (p["m"] * l * l + P1 + P2)) * mp.exp(-l * t)
    return float(-mp.quad(g, [0, 1, 100, 3000, 1e4, 60 / t, mp.inf]) / mp.pi)


def main():
    est = estimate(P)
    print("estimate", est)
    ig = []
    for eta in (0.05, est["eta"], 0.5, 0.95):
        for c in (-1e4, -700.0, -0.7, 0.0, 0.7, 999.3, 1e4):
            for t in (1e-6, 1e-3, 0.05, 1.0, 10.0):
                ig.append(dict(eta=eta, c=c, t=t, scaled=float(I_scaled(eta, c, t))))
    step = []
    X = 1e-3
    for T in (1e-4, 1e-3, 2e-3, 5e-3):
        for t in (1e-6, 1e-4, 1e-3, 2e-3, 5e-3, 0.02, 0.05, 0.2, 1.0, 10.0):
            fv = F_v(est, X, T, t)
            if t <= 0.02:
                fq = F_v_quad(est, X, T, t)
                assert abs(fq - fv) < 1e-9 * abs(est["k0"] * X), (fq, fv)
            step.append(dict(T=T, t=t, f_v=fv, f_r=F_r(est, X, T, t)))
        print("T", T, "done")
    spec = []
    for f in (0.1, 1.0, 10.0, 100.0, 300.0, 554.0, 1000.0):
        s = 2j * mp.pi * f
        P1, P2, Z = tf(P, s)
        ms2 = P["m"] * s * s
        for name, v in (("k11", P1 * (ms2 + P2) / Z), ("k12", P1 * P2 / Z), ("k22", P2 * (ms2 + P1) / Z)):
            spec.append(dict(f_hz=f, which=name, re=float(mp.re(v)), im=float(mp.im(v))))
    hr = [dict(t=t, h_r=h_r_exact(P, t)) for t in (1e-4, 1e-3, 5e-3, 0.02, 0.1)]
    out = dict(params=P, X=X, estimate=est, incomplete=ig, steplike=step, spectrum=spec, h_r=hr,
               note="generated by scripts/analysis_reference.py (mpmath %s, 40 digits)" % mp.__version__)
    with open(OUT, "w") as fh:
        json.dump(out, fh, indent=1)
    print("wrote", OUT)


OTHER_BUSHINGS = [dict(P, alpha1=0.075, alpha2=0.075), dict(P, alpha1=0.3, alpha2=0.3)]


def other_bushings():
    out = []
    for p in OTHER_BUSHINGS:
        est = estimate(p)
        print("alpha", p["alpha1"], est)
        out.append(dict(params=p, estimate=est))
    path = os.path.join(HERE, "..", "tests", "data", "analysis_estimate_other.json")
    with open(path, "w") as fh:
        json.dump(dict(cases=out, note="generated by scripts/analysis_reference.py --other-bushings"), fh, indent=1)
    print("wrote", path)


def fit_cramer_rao():
    """Linearised standard deviations of the fit (tests/analysis_fit.rs), independently:
    numpy, Jacobian of ln K12, ln K11 in theta = (ln m, ln k, ln c, logit alpha) by central
    differences (mpmath at 40 digits), 1 % noise. Three numbers per case: 'iid' = the
    Cramer-Rao bound for complex relative noise (= unweighted LS); 'relphase' = the bound
    for |K|(1+0.01 g1), phase(1+0.01 g2) (phase rows weighted 1/|phase|); 'unweighted_on_relphase'
    = the spread of unweighted LS on that noise (sandwich covariance)."""
    out = []
    asym = dict(m=0.3, k1=3e6, k2=1.2e6, c1=1.5e5, c2=2.5e5, alpha1=0.12, alpha2=0.25)
    names = ["m", "k1", "k2", "c1", "c2", "alpha1", "alpha2"]
    for label, p in (("default", P), ("asymmetric", asym)):
        th = [mp.log(p[n]) for n in names[:5]] + [mp.log(p[a] / (1 - p[a])) for a in names[5:]]

        def lnk(t, f):
            q = dict(zip(names[:5], [mp.exp(x) for x in t[:5]]))
            q["alpha1"], q["alpha2"] = [1 / (1 + mp.exp(-x)) for x in t[5:]]
            s = 2j * mp.pi * f
            P1, P2, Z = tf(q, s)
            return [mp.log(P1 * P2 / Z), mp.log(P1 * (q["m"] * s * s + P2) / Z)]

        for n in (200, 2000, 8000):
            f = np.exp(np.linspace(np.log(0.1), np.log(1000.0), n))
            rows, phases = [], []
            with mp.workdps(25):
                for fi in f:
                    base = lnk(th, fi)
                    phases += [abs(float(mp.im(b))) for b in base]
                    g = []
                    for i in range(7):
                        h = mp.mpf("1e-8")
                        a = list(th); a[i] += h
                        b = list(th); b[i] -= h
                        g.append([(x - y) / (2 * h) for x, y in zip(lnk(a, fi), lnk(b, fi))])
                    for c in range(2):
                        rows.append([float(mp.re(g[i][c])) for i in range(7)])
                        rows.append([float(mp.im(g[i][c])) for i in range(7)])
            J = np.array(rows)
            sd = np.array([[0.01, 0.01 * ph] for ph in phases]).reshape(-1)
            ch = np.array([1, 1, 1, 1, 1, 1 - p["alpha1"], 1 - p["alpha2"]])
            A = np.linalg.inv(J.T @ J)
            W = J / sd[:, None]
            out.append(dict(case=label, params=p, lines=n,
                            iid=list(np.sqrt(np.diag(A)) * 0.01 * ch),
                            relphase=list(np.sqrt(np.diag(np.linalg.inv(W.T @ W))) * ch),
                            unweighted_on_relphase=list(np.sqrt(np.diag(A @ (J.T * sd ** 2) @ J @ A)) * ch)))
            print(label, n, out[-1]["relphase"])
    path = os.path.join(HERE, "..", "tests", "data", "analysis_fit_cr.json")
    with open(path, "w") as fh:
        json.dump(dict(cases=out, note="generated by scripts/analysis_reference.py --fit-cr"), fh, indent=1)
    print("wrote", path)


if __name__ == "__main__":
    import sys
    if "--fit-cr" in sys.argv:
        fit_cramer_rao()
    elif "--other-bushings" in sys.argv:
        other_bushings()
    else:
        main()
