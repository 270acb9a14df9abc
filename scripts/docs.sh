#!/usr/bin/env bash
# Builds the documentation site into out/site/ (open out/site/index.html) with MkDocs and the
# Material theme from Debian's packages, installed here once (idempotent, as scripts/setup.sh).
#
# The sources are never edited by the build. The pages MkDocs reads are assembled in a
# build-time folder, out/docs-src/ (mkdocs.yml's docs_dir), so nothing generated is committed
# and nothing generated can drift from what it describes:
#   docs/*.md, docs/figures/         copied (the guides and docs/model.md), their mentions of
#                                    scenarios/README.md and python/README.md made links;
#   index.md                         README.md, its links into docs/ made site-relative;
#   changelog.md                     CHANGELOG.md;
#   reference/commands.md            generated from `debunch --help` and each subcommand's
#                                    --help, run on the built binary;
#   reference/scenario-files.md      scenarios/README.md  } with "SPEC n" shown as links to
#   reference/python-api.md          python/README.md     } model.md §n
# Then `mkdocs build --strict` (a link to a missing page fails) and two checks MkDocs 1.4
# does not make: every page is in mkdocs.yml's nav, and every link to an anchor (#...)
# lands on an id that exists.
#
# The binary is ${DEBUNCH:-build/debunch}; when the default is missing it is built with
# scripts/build.sh. DEBUNCH=/path/to/debunch bash scripts/docs.sh uses another one.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(mkdocs mkdocs-material)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "docs: installing ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

debunch=${DEBUNCH:-build/debunch}
if [ ! -x "$debunch" ]; then
  if [ -n "${DEBUNCH:-}" ]; then
    echo "docs: DEBUNCH=$DEBUNCH is not an executable" >&2
    exit 2
  fi
  bash scripts/build.sh
fi

src=out/docs-src
rm -rf "$src" out/site
mkdir -p "$src/reference"
cp -r docs/. "$src/"

DEBUNCH_BIN="$debunch" SRC="$src" /usr/bin/python3 - <<'PY'
import os, re, subprocess, textwrap
from markdown.extensions.toc import slugify

src = os.environ["SRC"]
exe = os.environ["DEBUNCH_BIN"]

# Section numbers of docs/model.md -> their anchors, as MkDocs' toc extension makes them.
anchors = {}
for line in open("docs/model.md", encoding="utf-8"):
    m = re.match(r"#{2,3} (\d+(?:\.\d+)?)\.? (.*)", line.rstrip("\n"))
    if m:
        anchors[m.group(1)] = slugify(line.lstrip("#").strip(), "-")

def model_links(text, prefix):
    """'SPEC n' or 'SPEC n.m' -> a link to model.md §n (outside code blocks)."""
    def link(m):
        n = m.group(1)
        if n not in anchors:
            raise SystemExit(f"docs: SPEC {n} has no section in docs/model.md")
        return f"[model.md §{n}]({prefix}model.md#{anchors[n]})"
    out, code = [], False
    for line in text.split("\n"):
        if line.startswith("```"):
            code = not code
        pattern = r"SPEC (\d+(?:\.\d+)?)"
        out.append(re.sub(pattern, r"model.md §\1", line) if code else re.sub(pattern, link, line))
    return "\n".join(out)

def write(path, text):
    with open(os.path.join(src, path), "w", encoding="utf-8") as f:
        f.write(text)

# In the copied pages, the repository's scenarios/README.md and python/README.md become
# links to their reference pages on the site.
for name in os.listdir(src):
    if name.endswith(".md"):
        path = os.path.join(src, name)
        text = open(path, encoding="utf-8").read()
        text = text.replace("`scenarios/README.md`", "[`scenarios/README.md`](reference/scenario-files.md)")
        text = text.replace("`python/README.md`", "[`python/README.md`](reference/python-api.md)")
        open(path, "w", encoding="utf-8").write(text)

# The front page: README.md with its repository paths made site paths.
readme = open("README.md", encoding="utf-8").read()
for repo_path, site_path in [("scenarios/README.md", "reference/scenario-files.md"),
                             ("python/README.md", "reference/python-api.md"),
                             ("CHANGELOG.md", "changelog.md")]:
    readme = readme.replace(f"]({repo_path})", f"]({site_path})")
readme = re.sub(r"\]\(docs/", "](", readme)
write("index.md", readme)
write("changelog.md", open("CHANGELOG.md", encoding="utf-8").read())

for repo_path, page in [("scenarios/README.md", "reference/scenario-files.md"),
                        ("python/README.md", "reference/python-api.md")]:
    text = open(repo_path, encoding="utf-8").read()
    text = re.sub(r"`docs/([a-z-]+\.md)`", r"[\1](../\1)", text)
    note = (f"\n!!! note \"Generated page\"\n    This page is `{repo_path}` of the repository, "
            "copied when the site is built.\n")
    first, _, rest = model_links(text, "../").partition("\n")
    write(page, first + "\n" + note + rest)

# The command reference, from the binary's own help.
def helptext(args):
    r = subprocess.run([exe, *args, "--help"], capture_output=True, text=True, check=True)
    return wrap(r.stdout.replace(exe, "debunch").rstrip())

def wrap(text, width=92):
    """Wraps CLI11's long lines, each option's description under its own column."""
    out = []
    for line in text.split("\n"):
        m = re.match(r"(\s+\S.*?\s{2,})(\S.*)", line)
        indent = " " * len(m.group(1)) if m and len(m.group(1)) < width // 2 else ""
        out.extend(textwrap.wrap(line, width, subsequent_indent=indent,
                                 break_on_hyphens=False, drop_whitespace=True,
                                 replace_whitespace=False) or [""])
    return "\n".join(out)

def subcommands(text):
    names, inside = [], False
    for line in text.split("\n"):
        if line.strip() == "Subcommands:":
            inside = True
        elif inside and re.match(r"  \S", line):
            names.append(line.split()[0])
        elif inside and line.strip() == "":
            inside = False
    return names

version = subprocess.run([exe, "--version"], capture_output=True, text=True,
                         check=True).stdout.strip()
page = ["# Command reference", "",
        f"Generated from `{version}`: the output of `debunch --help` and of each "
        "subcommand's `--help`, run when the site was built. The common flags and what "
        "each command writes are explained in [Getting started](../getting-started.md).", ""]
top = helptext([])
page += ["## `debunch`", "", "```text", top, "```", ""]
def add(path):
    text = helptext(path)
    page.extend([f"## `debunch {' '.join(path)}`", "", "```text", text, "```", ""])
    for sub in subcommands(text):
        add(path + [sub])
for sub in subcommands(top):
    add([sub])
write("reference/commands.md", "\n".join(page))
PY

mkdocs build --strict --quiet

# Two checks MkDocs 1.4 leaves out: a page missing from nav (only an INFO line there) and
# a link to an anchor that does not exist.
SRC="$src" /usr/bin/python3 - <<'PY'
import html.parser, os, re, sys, urllib.parse, yaml

src = os.environ["SRC"]
def nav_pages(node):
    if isinstance(node, str):
        yield node
    elif isinstance(node, list):
        for item in node:
            yield from nav_pages(item)
    elif isinstance(node, dict):
        for value in node.values():
            yield from nav_pages(value)
config = yaml.safe_load(open("mkdocs.yml", encoding="utf-8"))
in_nav = set(nav_pages(config["nav"]))
pages = {os.path.relpath(os.path.join(d, f), src)
         for d, _, files in os.walk(src) for f in files if f.endswith(".md")}
errors = [f"page not in mkdocs.yml's nav: {p}" for p in sorted(pages - in_nav)]
errors += [f"nav names a missing page: {p}" for p in sorted(in_nav - pages)]

class Page(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids, self.links = set(), []
    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "a" and "href" in a:
            self.links.append(a["href"])
site = "out/site"
parsed = {}
for d, _, files in os.walk(site):
    for f in files:
        if f.endswith(".html"):
            p = Page()
            p.feed(open(os.path.join(d, f), encoding="utf-8").read())
            parsed[os.path.normpath(os.path.join(d, f))] = p
for path, p in parsed.items():
    for href in p.links:
        url = urllib.parse.urlparse(href)
        if url.scheme or url.netloc or not url.fragment:
            continue
        target = os.path.normpath(os.path.join(os.path.dirname(path), url.path)) if url.path else path
        if target in parsed and url.fragment not in parsed[target].ids:
            errors.append(f"{os.path.relpath(path, site)}: no anchor #{url.fragment} in "
                          f"{os.path.relpath(target, site)}")
if errors:
    sys.exit("docs: " + "\ndocs: ".join(errors))
print(f"docs: {len(parsed)} pages in out/site (open out/site/index.html)")
PY
