"""Print the README's verdict tables ("What the reproduction shows") from a results database.

    python docs/readme_verdicts.py reproduction/results.sqlite

The tables are the report's own statuses and counts (``claims_and_readings``, the same calls
``report.md`` makes), so the README says no more than the report: paste the output over the two
tables. Over k = 1..9 (the paper's figures) and, when the run has larger k, over every k.
"""

import sys

from leaderlab._paper import FIGURE_KS, READING_CLAIMS
from leaderlab.experiments._results_db import read_results
from leaderlab.report._claims import HEADLINE_READING, claims_and_readings
from leaderlab.report._decisions import CONTRADICTED, NOT_EVALUABLE, SUPPORTED, UNDECIDED


def _counts(part):
    return f"{part.counts[SUPPORTED]}/{part.counts[CONTRADICTED]}/{part.counts[UNDECIDED]}"


def _cell(claim):
    parts = [p for p in claim.parts if p.status != NOT_EVALUABLE]
    if not parts:
        return claim.status
    return f"**{claim.status}**: " + "; ".join(f"{p.name} {p.status}, {_counts(p)}" for p in parts)


def main(path):
    results = read_results(path, migrate=False)
    ks = sorted(int(k) for k in results["k"].unique())
    narrow, readings = claims_and_readings(results, roles=None)
    wide = claims_and_readings(results, ks=ks, roles=None)[0] if ks[-1] > FIGURE_KS[-1] else None
    head = ["#", "claim", f"k = {FIGURE_KS[0]}..{FIGURE_KS[-1]}", "means only"]
    if wide:
        head += [f"k = {ks[0]}..{ks[-1]}", "means only"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for i, c in enumerate(narrow):
        row = [str(c.number), c.text, _cell(c), c.means_status]
        if wide:
            row += [_cell(wide[i]), wide[i].means_status]
        print("| " + " | ".join(row) + " |")
    print()
    print("| choose k-leader read as | " + " | ".join(f"claim {n}" for n in READING_CLAIMS) + " |")
    print("|---|" + "---|" * len(READING_CLAIMS))
    for reading, rc in readings.items():
        name = f"`{reading}`" + (" (headline)" if reading == HEADLINE_READING else "")
        cells = [f"{c.status} (" + "; ".join(_counts(p) for p in c.parts if p.status != NOT_EVALUABLE) + ")"
                 for c in rc]
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1])
