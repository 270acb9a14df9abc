#!/usr/bin/python3
"""Compare two output trees of scripts/identity.sh file by file, by sha256.

Every file under BASE_DIR and NEW_DIR (recursively) is hashed after a canonical form that
removes only the wall-time fields given on the command line (scripts/identity.sh lists
them at its top):

  --json-key K     in a .json file, the key K at any depth (the file is re-serialized
                   only when it holds one of these keys; otherwise its bytes are hashed)
  --csv-column C   in a .csv file, the column whose header is C
  --md-column C    in a .md file, the column of a Markdown table whose header cell is C
  --mask RE        in every text file, each match of the Python regex RE -> "<masked>"
  --sort-lines GLOB  in a file whose path (relative to the tree) matches GLOB, the lines
                   sorted (logs written by parallel workers, in the order they finish)
  --drop-line RE   in captured streams (files under _log/ ending in .stdout or .stderr),
                   every line matching RE (progress lines printed on a clock)

Files that are not UTF-8 text (PNG figures, ...) are hashed as they are. Prints one line
per file that differs or exists on one side only, then a count; writes the canonical
hashes of both trees to OUT_PREFIX.base.sha256 and OUT_PREFIX.new.sha256, and for every
differing text file its two canonical forms under OUT_PREFIX.diff/. Exit status 0 when
every file matches, 1 otherwise.
"""

import argparse
import csv
import fnmatch
import hashlib
import io
import json
import os
import re
import sys


def parse_args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("base_dir")
    p.add_argument("new_dir")
    p.add_argument("out_prefix")
    p.add_argument("--json-key", action="append", default=[])
    p.add_argument("--csv-column", action="append", default=[])
    p.add_argument("--md-column", action="append", default=[])
    p.add_argument("--mask", action="append", default=[])
    p.add_argument("--drop-line", action="append", default=[])
    p.add_argument("--sort-lines", action="append", default=[])
    return p.parse_args()


def files_under(root):
    out = []
    for dirpath, _dirs, names in os.walk(root):
        for n in names:
            full = os.path.join(dirpath, n)
            out.append(os.path.relpath(full, root))
    return sorted(out)


def strip_json_keys(value, keys):
    if isinstance(value, dict):
        return {k: strip_json_keys(v, keys) for k, v in value.items() if k not in keys}
    if isinstance(value, list):
        return [strip_json_keys(v, keys) for v in value]
    return value


def has_json_key(value, keys):
    if isinstance(value, dict):
        return any(k in keys or has_json_key(v, keys) for k, v in value.items())
    if isinstance(value, list):
        return any(has_json_key(v, keys) for v in value)
    return False


def canon_json(text, keys):
    if not keys:
        return text
    try:
        value = json.loads(text)
    except ValueError:
        return text
    if not has_json_key(value, keys):
        return text
    return json.dumps(strip_json_keys(value, keys), indent=1) + "\n"


def canon_csv(text, columns):
    if not columns:
        return text
    rows = list(csv.reader(io.StringIO(text, newline="")))
    if not rows:
        return text
    drop = [i for i, h in enumerate(rows[0]) if h in columns]
    if not drop:
        return text
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for r in rows:
        w.writerow([c for i, c in enumerate(r) if i not in drop])
    return buf.getvalue()


def md_cells(line):
    s = line.strip()
    if not (s.startswith("|") and s.endswith("|")):
        return None
    return [c.strip() for c in s[1:-1].split("|")]


def canon_md(text, columns):
    if not columns:
        return text
    out = []
    drop = None  # column indices dropped in the current table
    for line in text.split("\n"):
        cells = md_cells(line)
        if cells is None:
            drop = None
            out.append(line)
            continue
        if drop is None:  # a table's header row
            drop = [i for i, c in enumerate(cells) if c in columns]
        if drop:
            line = "| " + " | ".join(c for i, c in enumerate(cells) if i not in drop) + " |"
        out.append(line)
    return "\n".join(out)


def canonical(rel, data, args, masks, drops):
    if b"\0" in data:
        return data, False
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return data, False
    if rel.endswith(".json"):
        text = canon_json(text, set(args.json_key))
    elif rel.endswith(".csv"):
        text = canon_csv(text, set(args.csv_column))
    elif rel.endswith(".md"):
        text = canon_md(text, set(args.md_column))
    if rel.startswith("_log" + os.sep) and (rel.endswith(".stdout") or rel.endswith(".stderr")):
        # Progress bars redraw with \r: each redraw is a line of its own here.
        lines = re.split(r"\r\n|\r|\n", text)
        text = "\n".join(l for l in lines if not any(d.search(l) for d in drops))
    for m in masks:
        text = m.sub("<masked>", text)
    if any(fnmatch.fnmatchcase(rel, g) for g in args.sort_lines):
        text = "\n".join(sorted(text.split("\n")))
    return text.encode("utf-8"), True


def first_difference(a, b):
    la, lb = a.decode("utf-8").split("\n"), b.decode("utf-8").split("\n")
    for i in range(max(len(la), len(lb))):
        x = la[i] if i < len(la) else "<end of file>"
        y = lb[i] if i < len(lb) else "<end of file>"
        if x != y:
            return "line %d: base %r, new %r" % (i + 1, x[:100], y[:100])
    return "same lines, different line ends"


def main():
    args = parse_args()
    masks = [re.compile(m, re.M) for m in args.mask]
    drops = [re.compile(d) for d in args.drop_line]
    base = set(files_under(args.base_dir))
    new = set(files_under(args.new_dir))
    hashes = {"base": [], "new": []}
    differ = 0
    same = 0
    diff_dir = args.out_prefix + ".diff"
    for rel in sorted(base | new):
        if rel not in new:
            print("ONLY IN BASE  " + rel)
            differ += 1
            continue
        if rel not in base:
            print("ONLY IN NEW   " + rel)
            differ += 1
            continue
        forms = {}
        for side, root in (("base", args.base_dir), ("new", args.new_dir)):
            with open(os.path.join(root, rel), "rb") as f:
                forms[side] = canonical(rel, f.read(), args, masks, drops)
            hashes[side].append("%s  %s\n" % (hashlib.sha256(forms[side][0]).hexdigest(), rel))
        (a, text_a), (b, text_b) = forms["base"], forms["new"]
        if a == b:
            same += 1
            continue
        differ += 1
        ha, hb = hashlib.sha256(a).hexdigest()[:12], hashlib.sha256(b).hexdigest()[:12]
        where = first_difference(a, b) if text_a and text_b else "binary"
        print("DIFFERS       %s  (base %s, new %s; %s)" % (rel, ha, hb, where))
        if text_a and text_b:
            for side, data in (("base", a), ("new", b)):
                path = os.path.join(diff_dir, rel + "." + side)
                os.makedirs(os.path.dirname(path), exist_ok=True)
                with open(path, "wb") as f:
                    f.write(data)
    for side in hashes:
        with open("%s.%s.sha256" % (args.out_prefix, side), "w") as f:
            f.writelines(hashes[side])
    total = len(base | new)
    print("identity: %d files compared, %d identical, %d differ" % (total, same, differ))
    return 0 if differ == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
