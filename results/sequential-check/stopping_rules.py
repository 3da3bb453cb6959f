"""What stopping rules could save on the committed sequential maps (issue 13; cited in
results/REPRODUCTION.md, "Sequential ensembles").

Each cell's curvature-to-noise ratio delta = z / sqrt(n) is taken from its committed z-score;
the cell's curvature z-score is then simulated as Brownian motion with that drift at the looks
250, 500, ..., cap, and a rule's expected total realizations and undetermined cells are
averaged over replicas. `oracle` is the cost if every cell stopped exactly where |z| reaches
the threshold. `exact` is the group-sequential constant boundary whose lower crossing
probability at zero drift over the correlated looks is Phi(-z), computed by recursive
numerical integration (Jennison & Turnbull, ch. 19), against Bonferroni's.

    python3 results/sequential-check/stopping_rules.py      # from the repository root
"""
import numpy as np
import pyarrow.parquet as pq
from scipy.stats import norm

def cross_prob(b, t, h=0.02, top=8.0):
    # P_0(min_k Z_k < -b), Z_k = S(t_k)/sqrt(t_k), S Brownian
    t=np.asarray(t,float)
    z=np.arange(-b, top+1e-12, h); w=np.full(z.size,h); w[0]=w[-1]=h/2
    f=norm.pdf(z)  # density of Z_1 on continuation region
    for k in range(1,len(t)):
        d=t[k]-t[k-1]
        s_prev=z*np.sqrt(t[k-1]); s_new=z*np.sqrt(t[k])
        K=norm.pdf((s_new[:,None]-s_prev[None,:])/np.sqrt(d))*np.sqrt(t[k])/np.sqrt(d)
        f=K@(f*w)
    return 1-np.sum(f*w)
def boundary(z, t):
    target=norm.sf(z); lo,hi=z, z+1.5
    for _ in range(40):
        m=(lo+hi)/2
        if cross_prob(m,t)>target: lo=m
        else: hi=m
    return (lo+hi)/2

rng = np.random.default_rng(1)


def looks(first, cap, r=2.0):
    out, n = [], first
    while round(n) < cap:
        out.append(int(round(n)))
        n *= r
    out.append(cap)
    return out


def simulate(delta, t, b, fut=None, reps=100):
    t = np.array(t, float)
    cost = und = 0
    for _ in range(reps):
        inc = rng.normal(size=(len(delta), len(t))) * np.sqrt(np.diff(np.r_[0, t]))
        z = (np.cumsum(inc, axis=1) + delta[:, None] * t[None, :]) / np.sqrt(t)
        for i in range(len(delta)):
            for k in range(len(t)):
                if abs(z[i, k]) > b:
                    cost += t[k]
                    break
                if fut is not None and k < len(t) - 1:
                    cap, n = t[-1], t[k]
                    zc = abs(z[i, k]) * np.sqrt(cap / n)
                    sd = np.sqrt(cap / n - 1) if fut[0] == "predictive" else np.sqrt(1 - n / cap)
                    if norm.sf((b - zc) / sd) < fut[1]:
                        cost += t[k]
                        und += 1
                        break
            else:
                cost += t[-1]
                und += 1
    return cost / reps, und / reps


for name, fixed in [("ch4-prototype", 6000), ("ch3-class-f-map", 4000)]:
    d = pq.read_table(f"results/{name}/points.parquet").to_pandas()
    delta = (d.curvature_z / np.sqrt(d.realizations_used)).values
    cap = int(d.realizations_cap.iloc[0])
    base = fixed * len(d)
    print(f"{name}: fixed run {base}, committed sequential {d.realizations_used.sum() / base:.3f}")
    for z in (3.0, 3.55):
        n = np.clip((z / np.abs(delta)) ** 2, 250, cap)
        print(f"  oracle at |z| = {z}: {n.sum() / base:.3f}, {(n >= cap).sum()} cells need the cap")
    t = looks(250, cap)
    bonferroni, exact = norm.isf(norm.sf(3.0) / len(t)), boundary(3.0, t)
    print(f"  {len(t)} looks: Bonferroni {bonferroni:.3f}, exact group-sequential {exact:.3f}")
    for label, b, fut in [
        ("bonferroni", bonferroni, None),
        ("exact", exact, None),
        ("exact + predictive futility 0.05", exact, ("predictive", 0.05)),
        ("exact + conditional power 0.1", exact, ("conditional", 0.1)),
    ]:
        c, u = simulate(delta, t, b, fut)
        print(f"  {label:34s} cost {c / base:.3f} of the fixed run, {u:.2f} undetermined")
