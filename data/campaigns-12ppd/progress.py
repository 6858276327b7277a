import re, sys
pat = re.compile(r"impact (\d+)/\d+: e_n ([-\d.e]+), e_t ([-\d.e]+), eroded ([-\d.e]+) kg, largest damage ([-\d.e]+), rate ([-\d.e]+) ± ([-\d.e]+) kg/kg.*\(([\d.]+) s\)")
rows = {}
for line in open(sys.argv[1]):
    m = pat.search(line)
    if m:
        rows[int(m.group(1))] = m.groups()
out = open(sys.argv[2], "w")
out.write("impact,restitution_normal,restitution_tangential,eroded_mass_kg,max_damage,rate_kg_per_kg,rate_stderr_kg_per_kg,wall_s\n")
for k in sorted(rows):
    out.write(",".join(rows[k]) + "\n")
# 100-impact windows
n = max(rows)
print(sys.argv[1], "impacts", n)
for a in range(1, n + 1, 100):
    b = min(a + 99, n)
    m = [float(rows[i][3]) for i in range(a, b + 1) if i in rows]
    k = sum(1 for x in m if x > 0)
    en = sum(float(rows[i][1]) for i in range(a, b + 1) if i in rows) / len(m)
    print(f"{a:4d}-{b:4d}: eroded/impact {sum(m)/len(m):.3e} kg, {k} removing, mean e_n {en:.3f}")
