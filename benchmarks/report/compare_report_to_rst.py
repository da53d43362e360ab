"""Turn a comparison's report.md (pipe tables, '## ENV' sections) into reStructuredText for docs/results.rst.

Usage: python benchmarks/report/compare_report_to_rst.py OUTPUT/report.md > tables.rst
"""

import sys


def _cells(line: str) -> list[str]:
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def convert(markdown: str) -> str:
    out: list[str] = []
    lines = markdown.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("## "):
            title = line[3:].strip()
            out += [title, "^" * len(title), ""]
        elif line.startswith("|"):
            table = []
            while i < len(lines) and lines[i].startswith("|"):
                if not set(lines[i].replace("|", "").strip()) <= set("-: "):
                    table.append(_cells(lines[i]))
                i += 1
            out += [".. list-table::", "   :header-rows: 1", ""]
            for row in table:
                out.append("   * - " + (row[0] or " "))
                out += [f"     - {cell or ' '}" for cell in row[1:]]
            out.append("")
            continue
        elif line.startswith("# "):
            pass
        elif line.strip():
            out += [line, ""]
        i += 1
    return "\n".join(out)


if __name__ == "__main__":
    with open(sys.argv[1], encoding="utf-8") as file:
        print(convert(file.read()))
