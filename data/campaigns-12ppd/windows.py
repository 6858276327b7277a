"""Per-impact records of a finished campaign's JSON -> full-precision CSV, and the
rate over impact windows with two standard errors: i.i.d. (std/sqrt(n)) and batch means
(10 batches, for correlated impacts)."""
import json, sys, math
d = json.load(open(sys.argv[1]))
r = d["records"]
m_sphere = d["erodent_mass"] / d["impacts"]
if len(sys.argv) > 2:
    with open(sys.argv[2], "w") as f:
        f.write("impact,restitution_normal,restitution_tangential,eroded_mass_kg,detached_mass_kg,max_damage,crater_depth_m,contact_time_s,peak_force_n,wall_s\n")
        for i, x in enumerate(r, 1):
            f.write(f"{i},{x['restitution_normal']!r},{x['restitution_tangential']!r},{x['eroded_mass']!r},{x['detached_mass']!r},{x['max_damage']!r},{x['crater_depth']!r},{x['contact_time']!r},{x['peak_force']!r},{x['wall_time_s']:.2f}\n")
print(f"{sys.argv[1]}: {len(r)} impacts, sphere {m_sphere:.4e} kg, campaign rate {d['erosion_rate']:.4e} ± {d['erosion_rate_stderr']:.2e}, steady {d['steady_state']}, incubation {d['incubation_impacts']}, halves {d['half_rates']}")
def window(a, b):
    e = [r[i - 1]["eroded_mass"] for i in range(a, b + 1)]
    n = len(e); mu = sum(e) / n
    sd = math.sqrt(sum((x - mu) ** 2 for x in e) / (n - 1))
    k = 10; size = n // k
    bm = [sum(e[j * size:(j + 1) * size]) / size for j in range(k)]
    bmu = sum(bm) / k
    bse = math.sqrt(sum((x - bmu) ** 2 for x in bm) / (k - 1) / k)
    en = sum(r[i - 1]["restitution_normal"] for i in range(a, b + 1)) / n
    return mu / m_sphere, sd / math.sqrt(n) / m_sphere, bse / m_sphere, sum(1 for x in e if x > 0), en
for a, b in [(301, 600), (601, 1000), (601, 900), (101, 550), (551, 1000)]:
    if b <= len(r):
        w = window(a, b)
        print(f"  {a:4d}-{b:4d}: rate {w[0]:.4e} kg/kg, stderr iid {w[1]:.2e}, batch {w[2]:.2e}; {w[3]} impacts removing; mean e_n {w[4]:.3f}")
