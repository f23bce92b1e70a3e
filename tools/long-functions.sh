#!/usr/bin/env bash
# Lists the function bodies longer than LIMIT lines (default 80), longest first, as
# "lines file:line signature(...)": the guide's bound on a library function (tables and test
# bodies aside, which a reader judges from the list).
#
#   tools/long-functions.sh [LIMIT] [PATH...]     (default paths: src tools)
#
# A rough brace count, not a parser: comments, string, raw-string and char literals are
# stripped, preprocessor lines skipped; a '{' after a top-level ')' opens a function (namespace,
# class, struct, enum and union blocks are looked into, so member functions count; a lambda counts
# within its function). Not seen: a constructor whose initialiser list ends in braces, a(x) is fine.
set -euo pipefail
limit=${1:-80}
shift || true
[ $# -gt 0 ] || set -- src tools
find "$@" \( -name '*.cpp' -o -name '*.h' -o -name '*.cc' \) -type f | sort | while read -r f; do
  awk -v limit="$limit" -v file="$f" '
  function strip(s,   out, i, c, n) {
    # remove string, raw string and char literals and comments (/* */ and raw strings span lines)
    out = ""; n = length(s)
    for (i = 1; i <= n; i++) {
      c = substr(s, i, 1)
      if (incomment) { if (c == "*" && substr(s, i + 1, 1) == "/") { incomment = 0; i++ } continue }
      if (rawend != "") {
        # inside a raw string literal R"delim( ... )delim"
        if (substr(s, i, length(rawend)) == rawend) { i += length(rawend) - 1; rawend = "" }
        continue
      }
      if (c == "R" && substr(s, i + 1, 1) == "\"" && substr(s, i - 1, 1) !~ /[A-Za-z0-9_]/) {
        open = index(substr(s, i + 2), "(")
        if (open > 0) { rawend = ")" substr(s, i + 2, open - 1) "\""; i += open + 1; continue }
      }
      if (c == "/" && substr(s, i + 1, 1) == "*") { incomment = 1; i++; continue }
      if (c == "/" && substr(s, i + 1, 1) == "/") break
      if (c == "\"" || c == "\x27") {
        q = c; i++
        while (i <= n && substr(s, i, 1) != q) { if (substr(s, i, 1) == "\\") i++; i++ }
        continue
      }
      out = out c
    }
    return out
  }
  BEGIN { depth = 0; infunc = 0; sig = ""; incomment = 0; rawend = "" }
  {
    line = strip($0)
    if (line ~ /^[ \t]*#/) next
    for (k = 1; k <= length(line); k++) {
      c = substr(line, k, 1)
      if (c == "{") {
        if (!infunc) {
          # decide whether this brace opens a function body or a container block
          s = sig
          if (s ~ /\)[^;{}()]*$/ && s !~ /(^|[^A-Za-z_])(namespace|class|struct|enum|union)[^A-Za-z_]/ && s !~ /=[ \t]*$/ && s !~ /^[ \t]*(if|for|while|switch)[ \t]*\(/) {
            infunc = 1; fdepth = depth; start = NR; name = s
          }
        }
        depth++; sig = ""
      } else if (c == "}") {
        depth--; sig = ""
        if (infunc && depth == fdepth) {
          len = NR - start + 1
          if (len > limit) {
            gsub(/[ \t]+/, " ", name); sub(/^ /, "", name)
            paren = index(name, "(")
            if (paren > 0) name = substr(name, 1, paren - 1)
            sub(/ +$/, "", name)
            printf "%5d %s:%d %s(...)\n", len, file, start, name
          }
          infunc = 0
        }
      } else if (c == ";") {
        if (!infunc) sig = ""
      } else if (!infunc) {
        sig = sig c
      }
    }
    if (!infunc) sig = sig " "
  }' "$f"
done | sort -rn
