"""How many networks the paired rules need to decide the bodies' cells (issue 21, item 1).

From a results database of `paper-bodies` (or any run with models of bodies), claims 1 to 3 are
checked by the report's engine (`report._bodies.bodies_claims`, each model of bodies in turn and
the points) on the first N networks, N = 5, 10, ... up to what the database holds: per model,
how many cells are decided (supported or contradicted) of how many.

    python benchmarks/bodies_decided.py bodies.sqlite [--step 5]
"""

import argparse


def decided(claims):
    out = {}
    for n, _, pc, bc in claims:
        for who, c in (("points", pc), ("bodies", bc)):
            if c is None:
                continue
            d = t = 0
            for part in c.parts:
                if part.status == "not evaluable":
                    continue
                counts = part.counts
                d += counts["supported"] + counts["contradicted"]
                t += len(part.cells)
            out[who, n] = (d, t, c.status)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("db")
    ap.add_argument("--step", type=int, default=5)
    args = ap.parse_args()

    import leaderlab as ll
    from leaderlab.report._bodies import bodies_claims, body_roles

    rows = ll.read_results(args.db)
    reps = sorted(rows["repetition"].unique())
    print("| networks | model | claim 1 | claim 2 | claim 3 | decided cells |")
    print("|---|---|---|---|---|---|")
    for n in list(range(args.step, len(reps), args.step)) + [len(reps)]:
        sub = rows[rows["repetition"].isin(reps[:n])]
        done = sub.groupby("repetition").size()
        for i, role in enumerate(body_roles(sub)):
            res = decided(bodies_claims(sub, body=role))
            for who, name in (("points", "points"), ("bodies", role.model)):
                if who == "points" and i > 0:
                    continue
                cells = [res[who, c] for c in (1, 2, 3) if (who, c) in res]
                d, t = sum(c[0] for c in cells), sum(c[1] for c in cells)
                print(f"| {n} ({int(done.min())}-{int(done.max())} rows each) | {name} | "
                      + " | ".join(f"{res[who, c][2]} ({res[who, c][0]}/{res[who, c][1]})" if (who, c) in res
                                   else "-" for c in (1, 2, 3)) + f" | {d} of {t} |")


if __name__ == "__main__":
    main()
