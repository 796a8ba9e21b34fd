"""How the four scenarios' verdicts change with the simulated span (docs/REPRODUCTION.md).

    python docs/verdicts_vs_span.py

For each scenario and each t_end, the analysis window is the last 50 s, [t_end - 50, t_end), from
a zero start; also at a tighter tolerance, since the bouncing regimes are chaotic transients.
"""

import drillsweep

SPANS = (100.0, 200.0, 300.0, 600.0, 1000.0, 1500.0, 3000.0)
SCENARIOS = ("normal", "stick-slip", "bit-bounce", "stick-slip-bit-bounce")


def verdict(r) -> str:
    flags = [name for name, on in (("SS", r.stick_slip), ("BB", r.bit_bounce)) if on]
    return "+".join(flags) or "none"


def main() -> None:
    for rtol, atol in ((1e-8, 1e-10), (1e-10, 1e-12)):
        print(f"\nrtol {rtol:g}, atol {atol:g}; window = last 50 s (SS stick-slip, BB bit-bounce)\n")
        print("| scenario | " + " | ".join(f"{t:g} s" for t in SPANS) + " |")
        print("|---|" + "---|" * len(SPANS))
        for name in SCENARIOS:
            cells = []
            for t_end in SPANS:
                r = drillsweep.simulate(name, t_end=t_end, transient=t_end - 50.0, rtol=rtol,
                                        atol=atol)
                cells.append(verdict(r))
            print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
