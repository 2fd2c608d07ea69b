"""Text and Markdown tables for the scripts that summarize runs (scripts/slurm/steps.py,
bench/scale/stage_memory.py)."""


def print_table(header, rows, markdown=False):
    """Prints rows (lists of strings) under header: aligned columns (the first left, the others
    right), or a Markdown table."""
    if markdown:
        print("| " + " | ".join(header) + " |")
        print("|" + "---|" * len(header))
        for row in rows:
            print("| " + " | ".join(row) + " |")
        return
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(header)]
    for row in [header] + rows:
        print("  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                        for i, (c, w) in enumerate(zip(row, widths))).rstrip())
