"""table.json (from table.py) as the two tables of README.md."""
import json
from pathlib import Path

t = json.load(open(Path(__file__).with_name("table.json")))


def fails(o, n):
    f = o["fail"]
    return ("none" if not f else ", ".join(map(str, f))) if n == 10 else f"{len(f)} of {n}"


print("| variant | seeds 1–10 with a pair < 0.8 | K max (mean) | Jaccard min / mean | motion states (goal-specific) | end-state error max | seeds 11–30: seeds with a pair < 0.8 | K max (mean) | Jaccard min / mean | 60 demos: K max |")
print("|---|---|---|---|---|---|---|---|---|---|")
for name, r in t.items():
    a, b, c = r["hot 1-10"], r["hot 11-30"], r["hot 60"]
    print(f"| {name} | {fails(a, 10)} | {a['Kmax']} ({a['Kmean']:.1f}) | {a['jmin']:.2f} / {a['jmean']:.2f} | "
          f"{a['motion']:.1f} ({a['spec']:.1f}) | {a['err']:.2f} cm | {fails(b, 20)} | {b['Kmax']} ({b['Kmean']:.1f}) | "
          f"{b['jmin']:.2f} / {b['jmean']:.2f} | {c['Kmax']} |")
print()
print("| variant | seeds 1–10: K max (mean) | Jaccard min / mean | motion states (goal-specific) | end-state error max | seeds 11–30: K max (mean) | Jaccard min / mean | 60 demos: K max |")
print("|---|---|---|---|---|---|---|---|")
for name, r in t.items():
    a, b, c = r["rt 1-10"], r["rt 11-30"], r["rt 60"]
    print(f"| {name} | {a['Kmax']} ({a['Kmean']:.1f}) | {a['jmin']:.2f} / {a['jmean']:.2f} | {a['motion']:.1f} ({a['spec']:.1f}) | "
          f"{a['err']:.2f} cm | {b['Kmax']} ({b['Kmean']:.1f}) | {b['jmin']:.2f} / {b['jmean']:.2f} | {c['Kmax']} |")
