"""Design a setting and check its stability certificate (what `flexarm stability` prints).

Start from a preset, ask Theorem 1 of the paper for its certificate (premises decided
exactly, over the rationals), then change the design until every premise holds and the
theorem gives its decay rate C. Beside it, the tighter a-posteriori bound on |z1| along a
simulated run of the preset itself. Writes design_certificate.md (a table) and prints it.

    python examples/design_certificate.py            # about 5 s
"""

import os

import flexarm_sym as fa
from flexarm_sym.analysis import stability

PRESET = "designed"  # the setting to start from (any preset name)
QUICK = os.environ.get("FLEXARM_EXAMPLE_QUICK") == "1"  # the test suite's small run

base = fa.preset(PRESET)

# A design for which Theorem 1's premises hold: slower observer poles (a smaller ||P||)
# and sigma above 1/2 + ||P||^2; Q = q I with q chosen to maximise C (`--q-opt`).
design = base.replace(
    {
        "observer.poles": [-1.5] * 5,
        "controller.sigma": [2500.0] * 3,
    }
)

rows = []
for name, settings in ((PRESET, base), (f"{PRESET}, poles -1.5, sigma 2500", design)):
    cert = stability.certificate(settings, optimise_q=True)
    failing = ", ".join(cert.failing_premises).replace("||P||", "‖P‖") or "none"  # a | would split the cell
    rows.append((name, cert.hurwitz, cert.P_positive_definite, f"{cert.norm_P:.3g}", failing, cert.C))
    print(cert.message)

# The tighter bound needs a run: simulate the preset (shorter in the quick run) and bound
# |z1| over the second half of it from the loop's exact error dynamics.
run = fa.simulate(base, t_final=8.0 if QUICK else None)
tight = stability.tighter_bound(run, intervals=2000 if QUICK else 8000)

lines = [
    f"Theorem 1 for the `{PRESET}` preset and a design that meets its premises:",
    "",
    "| setting | A Hurwitz | P > 0 | ‖P‖ | failing premises | C |",
    "|---|---|---|---|---|---|",
]
lines += [f"| {n} | {h} | {p} | {norm} | {f} | {'-' if c is None else f'{c:.3g}'} |" for n, h, p, norm, f, c in rows]
lines += [
    "",
    f"Tighter a-posteriori bound along a {run.t[-1]:.0f}-s run of `{PRESET}`: "
    f"max |z1| <= {tight['bound']:.3g} rad over the window, observed {tight['observed_max_abs_z1']:.3g} rad.",
]
table = "\n".join(lines) + "\n"
with open("design_certificate.md", "w") as f:
    f.write(table)
print(table)
