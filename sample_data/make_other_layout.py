"""Write sample_data/table7_other_layout.csv: thesis Table 7 re-exported in another lab's layout.

The values are the real Table 7 records (not synthetic), converted exactly into other
units and layout, to exercise ingest: semicolon delimiter, decimal comma, Latin-1
encoding, German headers with a units row (read through
sample_data/column_map_other_layout.json), psi / psia / inch / cm3/min / kPa / degF.
Processing it must give the same permeability as sample_data/table7_lab_export.txt.

    python sample_data/make_other_layout.py
"""
import csv
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE / "table7_lab_export.txt"
OUT = HERE / "table7_other_layout.csv"
PSI = 6894.757293168361


def fmt(x):
    return f"{x:.10g}".replace(".", ",")


def main():
    rows = list(csv.reader(SRC.open(encoding="utf-8"), delimiter="\t"))
    head = ["Zeit", "Schließdruck", "Porendruck", "Weg links", "Weg rechts", "Durchfluss", "Differenzdruck",
            "Temperatur"]
    units = ["hh:mm:ss", "psi", "psia", "in", "in", "cm3/min", "kPa", "°F"]
    lines = [";".join(head), ";".join(units)]
    for r in rows[1:]:
        t, pc, pp, lt1, lt2 = r[0], float(r[1]), float(r[2]), float(r[4]), float(r[5])
        q, dp, temp = float(r[10]), float(r[11]), float(r[12])
        lines.append(";".join([t, fmt(pc * 1e5 / PSI), fmt(pp * 1e5 / PSI + 101325 / PSI), fmt(lt1 / 25.4),
                               fmt(lt2 / 25.4), fmt(q), fmt(dp / 10), fmt(temp * 1.8 + 32)]))
    OUT.write_bytes(("\r\n".join(lines) + "\r\n").encode("latin-1"))
    print("wrote", OUT)


if __name__ == "__main__":
    main()
