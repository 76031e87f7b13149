"""Write sample_data/table7_german_headers.csv and sample_data/column_map_german_headers.json.

Derived, not synthetic and not measured anew: the records of sample_data/table7_lab_export.txt
(thesis Table 7) re-written, value for value, as a German-language acquisition system exports
them: semicolon delimiter, decimal comma, UTF-8, German headers with the unit in brackets, and
the two width sensors' raw readings only (the source's pack-width columns wf1, wf2 and wfAVG are
left out: labkit derives the widths from the readings and table7_run.toml's zero offsets). Most
headers are matched by schemas/channels.json's aliases (Zeit, Schließdruck, Porendruck,
Durchfluss, Differenzdruck, Temperatur, ...); the width sensors carry this lab's own names
("Messwert Weg li", "Messwert Weg re"), which only the column map names, so without it the
log has no pack width. Deterministic: no random numbers; running it again gives the same bytes.

    python sample_data/make_german_headers.py [FOLDER]

FOLDER (default: this script's folder) is where the two files are written.
"""
import csv
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE / "table7_lab_export.txt"
OUT = "table7_german_headers.csv"
MAP = "column_map_german_headers.json"
#: the source's header (name before the unit) -> the German header's name; the unit is kept
GERMAN = {"Elapsed Time": "Zeit", "Pc": "Schließdruck", "Pp": "Porendruck", "Closure Stress": "Schließspannung",
          "LT-321": "Messwert Weg li", "LT-322": "Messwert Weg re", "wf1": "Spaltweite 1", "wf2": "Spaltweite 2",
          "wfAVG": "Spaltweite", "A": "Querschnittsfläche", "Q": "Durchfluss", "Δp": "Differenzdruck",
          "T": "Temperatur", "k": "Permeabilität"}
#: the source's pack-width columns, not in the German export
LEFT_OUT = ("wf1", "wf2", "wfAVG")
COLUMN_MAP = {"columns": {"Messwert Weg li": {"channel": "lvdt_1"}, "Messwert Weg re": {"channel": "lvdt_2"}},
              "ignore": []}


def german_header(cell: str) -> str:
    name, _, unit = cell.partition(" [")
    return f"{GERMAN[name.strip()]} [{unit}"


def main(folder=HERE):
    folder = Path(folder)
    rows = list(csv.reader(SRC.open(encoding="utf-8"), delimiter="\t"))
    keep = [i for i, c in enumerate(rows[0]) if c.partition(" [")[0].strip() not in LEFT_OUT]
    lines = [";".join(german_header(rows[0][i]) for i in keep)]
    lines += [";".join(r[i].replace(".", ",") for i in keep) for r in rows[1:] if r]
    (folder / OUT).write_text("\n".join(lines) + "\n", encoding="utf-8")
    (folder / MAP).write_text(json.dumps(COLUMN_MAP, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    print(f"wrote {OUT} ({len(lines) - 1} records) and {MAP} in {folder}")


if __name__ == "__main__":
    main(*sys.argv[1:2])
