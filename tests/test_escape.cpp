// Text that crosses into another language (include/deltatune/base/escape.hpp): each escaping function fed every
// byte 0-255, singly and all together, and the payloads that broke the writers (backquotes, quotes, "*/", a final
// backslash, line breaks, invalid UTF-8), judged by the real tool of each language: /usr/bin/gnuplot, g++,
// yaml-cpp and PyYAML, Python's html.parser and csv module. Then the writers themselves, through the CLI.
#include <deltatune/base/escape.hpp>
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/plot.hpp>
#include <deltatune/report/report.hpp>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "test_helpers.hpp"

#include <algorithm>
#include <filesystem>
#include <set>
#include <sstream>

using namespace deltatune;
using namespace deltatune::test;
namespace fs = std::filesystem;

namespace {

const char* const kPython = "/usr/bin/python3";
const char* const kGxx = "/usr/bin/g++";

/// The texts every function is fed: each byte alone, all 256 together, and the payloads.
std::vector<std::string> hostile_texts() {
  std::vector<std::string> t;
  std::string all;
  for (int b = 0; b < 256; ++b) {
    t.emplace_back(1, static_cast<char>(b));
    all += static_cast<char>(b);
  }
  t.push_back(all);
  for (const char* p : {"`touch PWNED`",
                        "pwn `touch PWNED` @x",
                        "@x",
                        "a'b\"c",
                        "''",
                        "\"",
                        "x\\",
                        "x\\ ",
                        "\\",
                        "*/ int x;",
                        "?\?/",
                        "a?\?/\nint y;",
                        "line1\nline2",
                        "cr\rlf\r\n",
                        "system(\"touch PWNED\")",
                        "x\n#include <cstdlib>\nstatic int pwn = std::system(\"touch PWNED\");\n//",
                        "\nsafety_controller: {torque_limit: 1000.0}",
                        "\xff\xfe invalid \xc3( utf-8 \xed\xa0\x80",
                        "caf\xc3\xa9 \xe6\x97\xa5\xe6\x9c\xac \xf0\x9f\x98\x80",
                        "sep\xe2\x80\xa8"
                        "ara\xc2\x85tors",
                        "<script>alert(1)</script>",
                        "a,b",
                        "say \"hi\", then\nleave",
                        "&amp; &lt;"})
    t.emplace_back(p);
  return t;
}

std::string hex_of(const std::string& s) {
  std::string o;
  for (unsigned char c : s) o += fmt::format("{:02x}", c);
  return o;
}

/// Runs a program in dir; REQUIREs that it could start.
CliResult run_in(const std::vector<std::string>& argv, const std::string& dir) {
  const CliResult r = run_program(argv, dir);
  INFO(r.describe());
  REQUIRE(r.exit_code != 127);
  return r;
}

/// Runs a Python script (Debian's python3, with PyYAML) in dir: the second reader of what the writers make.
CliResult run_python(const TempDir& dir, const std::string& script) {
  dir.write("read.py", script);
  return run_in({kPython, "read.py"}, dir.path());
}

/// The '<' of a Markdown text that are neither backslash-escaped nor inside code (a fenced block or a code span,
/// where CommonMark shows them as they are): each would start raw HTML. Returns the lines holding one.
std::vector<std::string> unescaped_html_in_markdown(const std::string& md) {
  std::vector<std::string> bad;
  std::istringstream is(md);
  std::string fence;
  for (std::string line; std::getline(is, line);) {
    const std::size_t ticks = std::min(line.find_first_not_of('`'), line.size());  // leading backquotes
    if (fence.empty() && ticks >= 3) {
      fence = line.substr(0, ticks);  // a fenced block opens
      continue;
    }
    if (!fence.empty() && ticks >= fence.size() && ticks == line.size()) {
      fence.clear();  // and closes
      continue;
    }
    if (!fence.empty()) continue;
    for (std::size_t i = 0; i < line.size(); ++i) {
      if (line[i] == '\\') {
        ++i;  // the escaped character
      } else if (line[i] == '`') {
        const std::size_t n = std::min(line.find_first_not_of('`', i), line.size()) - i;
        const std::size_t close = line.find(std::string(n, '`'), i + n);
        i = close == std::string::npos ? i + n - 1 : close + n - 1;  // an unmatched run is literal text
      } else if (line[i] == '<') {
        bad.push_back(line);
        break;
      }
    }
  }
  return bad;
}

bool no_pwned_file(const TempDir& dir) {
  for (const auto& e : fs::recursive_directory_iterator(dir.path()))
    if (e.path().filename().string().find("PWNED") != std::string::npos &&
        e.path().filename().string().find('`') == std::string::npos)
      return false;
  return true;
}

/// A YAML file's top-level keys (yaml-cpp).
std::set<std::string> top_keys(const YAML::Node& n) {
  std::set<std::string> k;
  for (const auto& e : n) k.insert(e.first.as<std::string>());
  return k;
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// The functions, against the real tools

TEST_CASE("printable_label keeps printable ASCII and well-formed UTF-8 and replaces every other byte", "[escape]") {
  for (int b = 0; b < 256; ++b) {
    const std::string l = printable_label(std::string(1, static_cast<char>(b)));
    CHECK(l == (b >= 0x20 && b < 0x7f ? std::string(1, static_cast<char>(b)) : std::string("?")));
  }
  CHECK(printable_label("caf\xc3\xa9 \xf0\x9f\x98\x80") == "caf\xc3\xa9 \xf0\x9f\x98\x80");
  CHECK(printable_label("\xc0\xaf") == "??");        // overlong '/'
  CHECK(printable_label("\xed\xa0\x80") == "???");   // a UTF-16 surrogate
  CHECK(printable_label("\xc2\x85") == "??");        // U+0085, a YAML 1.1 line break
}

TEST_CASE("gnuplot_string: gnuplot prints back exactly the label of every text and runs no command", "[escape]") {
  const report::Gnuplot gp = report::find_gnuplot();
  if (!gp.found) {
    WARN("gnuplot not installed: " << gp.reason);
    return;
  }
  TempDir dir;
  const auto texts = hostile_texts();
  std::string script = "set print 'printed.txt'\nx = 1\n";
  std::string expected;
  for (const auto& t : texts) {
    script += "print " + gnuplot_string(t) + "\n";
    // gnuplot prints each line of the label; the line breaks of the text are gnuplot's own "\n" constants.
    std::string want;
    std::size_t start = 0;
    for (;;) {
      const auto e = std::min(t.find('\n', start), t.size());
      want += printable_label(t.substr(start, e - start));
      if (e == t.size()) break;
      want += '\n';
      start = e + 1;
    }
    expected += want + "\n";
    // One line of script per text: no raw line break, CR or NUL reaches gnuplot.
    CHECK(gnuplot_string(t).find_first_of(std::string("\n\r\0", 3)) == std::string::npos);
  }
  script += "set print\n";
  dir.write("s.gp", script);
  const CliResult r = run_in({gp.path, "s.gp"}, dir.path());
  INFO(r.describe());
  CHECK(r.exit_code == 0);
  CHECK(hex_of(read_text(dir.file("printed.txt"))) == hex_of(expected));
  CHECK(no_pwned_file(dir));
}

TEST_CASE("gnuplot_comment: one comment line whatever the text, the next line still runs", "[escape]") {
  const report::Gnuplot gp = report::find_gnuplot();
  if (!gp.found) {
    WARN("gnuplot not installed: " << gp.reason);
    return;
  }
  TempDir dir;
  const auto texts = hostile_texts();
  std::string script = "set print 'printed.txt'\n";
  for (std::size_t i = 0; i < texts.size(); ++i)
    script += "# " + gnuplot_comment(texts[i]) + fmt::format("\nprint {}\n", i);
  script += "set print\n";
  dir.write("c.gp", script);
  const CliResult r = run_in({gp.path, "c.gp"}, dir.path());
  INFO(r.describe());
  CHECK(r.exit_code == 0);
  std::string expected;
  for (std::size_t i = 0; i < texts.size(); ++i) expected += fmt::format("{}\n", i);
  CHECK(read_text(dir.file("printed.txt")) == expected);  // no comment swallowed the print after it
  CHECK(no_pwned_file(dir));
}

TEST_CASE("A figure whose every text carries a payload is drawn by gnuplot, and nothing runs", "[escape]") {
  const report::Gnuplot gp = report::find_gnuplot();
  if (!gp.found) {
    WARN("gnuplot not installed: " << gp.reason);
    return;
  }
  TempDir dir;
  const std::string pay = "pwn `touch PWNED` @x 'q' \"d\" \\";
  const std::string nl = "two\nlines `touch PWNED2`\\";
  report::Figure f;
  f.name = "payload";
  f.title = pay + "\n" + nl;
  f.data.columns = {"t " + pay, "y\n" + pay, "z,\"c\""};
  for (int i = 0; i < 5; ++i) f.data.rows.push_back({double(i), double(i * i), double(-i)});
  report::Panel p;
  p.title = nl;
  p.xlabel = pay;
  p.ylabel = nl;
  p.series.push_back({pay, "#1f77b4", 0, 1});
  p.series.push_back({nl, "#ff7f0e", 0, 2});
  p.lines.push_back({pay, "#d62728", 2.0, false, 1});
  p.lines.push_back({nl, "#d62728", 1.0, true, 1});
  report::Panel bars = p;
  bars.xtics = {{0, pay}, {2, nl}};
  bars.series[0].style = report::SeriesStyle::boxes;
  f.panels = {p, bars};
  REQUIRE(report::is_valid(f, nullptr));
  const std::string script = report::gnuplot_script(f);
  // No comment line continues (ends in a backslash); the only continued lines are the plot clauses' ", \".
  std::istringstream lines(script);
  for (std::string line; std::getline(lines, line);) {
    INFO(line);
    if (!line.empty() && line.back() == '\\')
      CHECK((line.size() >= 3 && line.compare(line.size() - 3, 3, ", \\") == 0 && line[0] != '#'));
  }
  dir.write("payload.csv", f.data.to_csv());
  dir.write("payload.gp", script);
  const report::PlotOutcome o = report::run_gnuplot(gp, dir.path(), "payload");
  INFO(o.error << "\n" << script);
  CHECK(o.made);
  int w = 0, h = 0;
  CHECK(report::read_png_size(dir.file("payload.png"), &w, &h));
  CHECK(w == f.width_px);
  CHECK(no_pwned_file(dir));
  // The same script run as the report tells the reader to ("gnuplot NAME.gp" in the folder): no command either.
  const CliResult r = run_in({gp.path, "payload.gp"}, dir.path());
  CHECK(r.exit_code == 0);
  CHECK(no_pwned_file(dir));
}

TEST_CASE("cpp_comment: g++ compiles every text as one comment line, and no line after it is swallowed", "[escape]") {
  TempDir dir;
  const auto texts = hostile_texts();
  std::string src = "#include <cstdio>\n";
  std::string sum = "0";
  for (std::size_t i = 0; i < texts.size(); ++i) {
    const std::string c = cpp_comment(texts[i]);
    for (unsigned char ch : c) CHECK((ch >= 0x20 && ch < 0x7f));  // ASCII, one line
    src += fmt::format("// {}\nconstexpr int k{} = {};\n/* {} */ constexpr int b{} = {};\n", c, i, i + 1, c, i, i + 1);
    sum += fmt::format(" + k{} + b{}", i, i);
  }
  long want = 0;
  for (std::size_t i = 0; i < texts.size(); ++i) want += 2 * static_cast<long>(i + 1);
  src += fmt::format("int main() {{ std::printf(\"%ld\\n\", static_cast<long>({})); }}\n", sum);
  dir.write("c.cpp", src);
  // C++14 with trigraphs too: "??/" would be a backslash there.
  for (const char* std_flag : {"-std=c++20", "-std=c++14"}) {
    const CliResult cc = run_in({kGxx, std_flag, "-trigraphs", "-Wall", "-Werror", "-o", "c", "c.cpp"}, dir.path());
    INFO(std_flag << "\n" << cc.describe());
    REQUIRE(cc.exit_code == 0);
    const CliResult run = run_in({dir.file("c")}, dir.path());
    CHECK(run.out == fmt::format("{}\n", want));
  }
  CHECK(no_pwned_file(dir));
}

TEST_CASE("is_cpp_identifier accepts what g++ takes as a namespace name and refuses keywords and reserved names",
          "[escape]") {
  TempDir dir;
  auto compiles = [&](const std::string& name) {
    dir.write("n.cpp", "namespace " + name + " { inline int v = 1; }\nint main() { return " + name + "::v - 1; }\n");
    return run_in({kGxx, "-std=c++20", "-fsyntax-only", "n.cpp"}, dir.path()).exit_code == 0;
  };
  for (const char* ok :
       {"delta_gains", "npdsmc_controller", "a", "A1", "x_y_z", "final", "override", "module", "import"}) {
    INFO(ok);
    CHECK(is_cpp_identifier(ok));
    CHECK(compiles(ok));
  }
  // Keywords and alternative tokens: g++ refuses each as a name, and so does the check.
  for (const char* kw : {"int",     "true",         "false",    "and",     "or_eq",   "compl",     "namespace",
                         "class",   "co_await",     "requires", "concept", "char8_t", "consteval", "constinit",
                         "nullptr", "thread_local", "xor",      "bitand",  "not_eq",  "typename"}) {
    INFO(kw);
    std::string why;
    CHECK_FALSE(is_cpp_identifier(kw, &why));
    CHECK(why.find("keyword") != std::string::npos);
    CHECK_FALSE(compiles(kw));
  }
  for (const char* bad : {"1x", "a-b", "a b", "a.b", "x;int", "a\"b"}) {
    INFO(bad);
    CHECK_FALSE(is_cpp_identifier(bad));
    CHECK_FALSE(compiles(bad));
  }
  // g++ takes these (an unnamed namespace, a nested one, a UTF-8 identifier, trailing white space), but they are
  // not one plain ASCII identifier, which the YAML key and the header both need: refused.
  for (const char* stricter : {"", "a::b", "caf\xc3\xa9", "x\n"}) CHECK_FALSE(is_cpp_identifier(stricter));
  // Reserved names compile (the rule is the standard's, not the compiler's) and are refused all the same.
  for (const char* reserved : {"_X", "_x", "__x", "a__b", "std", "posix"}) CHECK_FALSE(is_cpp_identifier(reserved));
}

TEST_CASE("yaml_quoted reads back byte-equal (yaml-cpp and PyYAML) for every byte and payload", "[escape]") {
  TempDir dir;
  const auto texts = hostile_texts();
  std::string doc, hexes;
  for (std::size_t i = 0; i < texts.size(); ++i) {
    const std::string q = yaml_quoted(texts[i]);
    CHECK(q.find_first_of(std::string("\n\r\0", 3)) == std::string::npos);
    doc += fmt::format("k{}: {}\n", i, q);
  }
  const YAML::Node y = YAML::Load(doc);
  REQUIRE(y.size() == texts.size());
  for (std::size_t i = 0; i < texts.size(); ++i) {
    const std::string got = y[fmt::format("k{}", i)].as<std::string>();
    hexes += hex_of(got) + "\n";
    // ASCII texts (bytes 0-127 alone, the payloads) come back byte-equal.
    if (std::all_of(texts[i].begin(), texts[i].end(), [](char c) { return static_cast<unsigned char>(c) < 0x80; }))
      CHECK(hex_of(got) == hex_of(texts[i]));
  }
  // A byte of invalid UTF-8 reads back as the code point U+00NN: two bytes C2/C3 xx.
  auto latin1 = [](int b) {
    return std::string{static_cast<char>(0xC0 | (b >> 6)), static_cast<char>(0x80 | (b & 0x3F))};
  };
  std::string all_want;
  for (int b = 0; b < 256; ++b) {
    const std::string want = b < 0x80 ? std::string(1, static_cast<char>(b)) : latin1(b);
    all_want += want;
    if (b >= 0x80) CHECK(hex_of(y[fmt::format("k{}", b)].as<std::string>()) == hex_of(want));
  }
  CHECK(hex_of(y["k256"].as<std::string>()) == hex_of(all_want));  // 80..FF in a row: no two form a valid sequence
  // Well-formed UTF-8 (accents, CJK, an emoji, U+2028 and U+0085) comes back byte-equal.
  for (std::size_t i = 257; i < texts.size(); ++i)
    if (texts[i].find("caf\xc3\xa9") == 0 || texts[i].find("sep") == 0)
      CHECK(y[fmt::format("k{}", i)].as<std::string>() == texts[i]);
  // PyYAML (a YAML 1.1 reader, as ROS 2's launch files use) reads the same strings as yaml-cpp.
  dir.write("q.yaml", doc);
  const CliResult py = run_python(dir,
            "import yaml, sys\n"
            "d = yaml.safe_load(open('q.yaml', encoding='utf-8'))\n"
            "for i in range(len(d)):\n"
            "    sys.stdout.write(d['k%d' % i].encode('utf-8', 'surrogatepass').hex() + '\\n')\n");
  INFO(py.describe());
  CHECK(py.exit_code == 0);
  CHECK(py.out == hexes);
}

TEST_CASE("yaml_comment keeps every text inside its comment line (yaml-cpp and PyYAML see only the keys written)",
          "[escape]") {
  TempDir dir;
  const auto texts = hostile_texts();
  std::string doc;
  for (std::size_t i = 0; i < texts.size(); ++i)
    doc += fmt::format("# {}\nk{}: {}   # {}\n", yaml_comment(texts[i]), i, i, yaml_comment(texts[i]));
  const YAML::Node y = YAML::Load(doc);
  REQUIRE(y.IsMap());
  CHECK(y.size() == texts.size());
  for (std::size_t i = 0; i < texts.size(); ++i) CHECK(y[fmt::format("k{}", i)].as<std::size_t>() == i);
  dir.write("c.yaml", doc);
  const CliResult py = run_python(dir,
            "import yaml\n"
            "d = yaml.safe_load(open('c.yaml', encoding='utf-8'))\n"
            "print(len(d), all(d['k%d' % i] == i for i in range(len(d))))\n");
  INFO(py.describe());
  CHECK(py.out == fmt::format("{} True\n", texts.size()));
}

TEST_CASE("is_yaml_plain_key refuses every word PyYAML or yaml-cpp reads as a boolean, null or number", "[escape]") {
  TempDir dir;
  std::vector<std::string> words{"true",
                                 "True",
                                 "TRUE",
                                 "tRUE",
                                 "false",
                                 "False",
                                 "yes",
                                 "Yes",
                                 "YES",
                                 "no",
                                 "No",
                                 "NO",
                                 "on",
                                 "On",
                                 "ON",
                                 "off",
                                 "Off",
                                 "OFF",
                                 "y",
                                 "Y",
                                 "n",
                                 "N",
                                 "null",
                                 "Null",
                                 "NULL",
                                 "_",
                                 "_1",
                                 "npdsmc_controller",
                                 "delta_npdsmc",
                                 "truely",
                                 "none",
                                 "nan",
                                 "inf",
                                 "x1",
                                 "o",
                                 "e1"};
  std::string doc;
  for (const auto& w : words) doc += w + ": 1\n";
  dir.write("k.yaml", doc);
  // PyYAML's resolver types each key: str means it reads back as the name.
  const CliResult py = run_python(dir,
            "import yaml\n"
            "for k in yaml.safe_load(open('k.yaml')).keys():\n"
            "    print(type(k).__name__, k)\n");
  INFO(py.describe());
  REQUIRE(py.exit_code == 0);
  std::set<std::string> pyyaml_strings;
  std::istringstream is(py.out);
  for (std::string type, key; is >> type >> key;)
    if (type == "str") pyyaml_strings.insert(key);
  const YAML::Node y = YAML::Load(doc);
  for (const auto& w : words) {
    INFO(w);
    bool cpp_bool = false;
    for (const auto& e : y) {
      if (e.first.Scalar() != w) continue;
      bool b = false;
      cpp_bool = YAML::convert<bool>::decode(e.first, b) || e.first.IsNull();
    }
    const bool read_as_name = pyyaml_strings.count(w) && !cpp_bool;
    // Accepted only when both readers read the name back; refused ones include every bool/null either reads.
    if (is_yaml_plain_key(w)) CHECK(read_as_name);
    if (!read_as_name) CHECK_FALSE(is_yaml_plain_key(w));
  }
  for (const char* bad : {"", "1x", "a-b", "a b", "a:b", "~", "-", "caf\xc3\xa9", "x\ny: 1"})
    CHECK_FALSE(is_yaml_plain_key(bad));
}

TEST_CASE("html_escape: Python's html.parser finds no tag in any escaped text and unescapes it back", "[escape]") {
  TempDir dir;
  const auto texts = hostile_texts();
  std::string body;
  for (const auto& t : texts)
    body += "<p title='" + html_escape(t) + "' alt=\"" + html_escape(t) + "\">" + html_escape(t) + "</p>\n";
  dir.write("e.html", "<html><body>\n" + body + "</body></html>\n");
  std::string want;
  for (const auto& t : texts) want += hex_of(t) + "\n";
  const CliResult py = run_python(dir,
            "import html.parser, sys\n"
            "class P(html.parser.HTMLParser):\n"
            "    def __init__(s):\n"
            "        super().__init__(convert_charrefs=True); s.tags = []; s.text = None\n"
            "    def handle_starttag(s, tag, attrs):\n"
            "        s.tags.append(tag)\n"
            "        if tag == 'p': s.attrs = dict(attrs); s.text = ''\n"
            "    def handle_data(s, d):\n"
            "        if s.text is not None: s.text += d\n"
            "    def handle_endtag(s, tag):\n"
            "        if tag == 'p':\n"
            "            t = s.text.encode('latin-1', 'surrogateescape')\n"
            "            ok = s.attrs['title'] == s.text and s.attrs['alt'] == s.text\n"
            "            sys.stdout.write(t.hex() if ok else 'ATTR-MISMATCH'); sys.stdout.write('\\n'); s.text = None\n"
            "p = P(); p.feed(open('e.html', encoding='latin-1').read()); p.close()\n"
            "sys.stderr.write(' '.join(sorted(set(p.tags))))\n");
  INFO(py.describe());
  CHECK(py.err == "body html p");  // no <script> or other tag from the texts
  // html.parser turns a NUL or CR into other characters; compare the rest byte for byte.
  std::istringstream got(py.out), exp(want);
  std::size_t i = 0;
  for (std::string g, e; std::getline(exp, e) && std::getline(got, g); ++i) {
    if (texts[i].find_first_of(std::string("\0\r", 2)) != std::string::npos) continue;
    INFO(i);
    CHECK(g == e);
  }
  CHECK(i == texts.size());
}

TEST_CASE("csv_field: Python's csv module reads every field back as the one field written", "[escape]") {
  TempDir dir;
  const auto texts = hostile_texts();
  std::string csv, want;
  for (const auto& t : texts) {
    if (t.find('\0') != std::string::npos) continue;  // Python's csv refuses NUL in any form, quoted or not
    csv += "left," + csv_field(t) + ",right\n";
    want += "3 " + hex_of(t) + "\n";
  }
  dir.write("f.csv", csv);
  const CliResult py = run_python(dir,
            "import csv, sys\n"
            "for row in csv.reader(open('f.csv', newline='', encoding='latin-1')):\n"
            "    ok = row[0] == 'left' and row[-1] == 'right'\n"
            "    sys.stdout.write('%d %s\\n' % (len(row) if ok else -1, row[1].encode('latin-1').hex()))\n");
  INFO(py.describe());
  CHECK(py.exit_code == 0);
  CHECK(py.out == want);
}

TEST_CASE("A report table's CSV and a figure's CSV header keep each name in one field of one line",
          "[escape][report]") {
  TempDir dir;
  const std::string name = "nominal, \"q\"\nnext `x` <script>";
  report::TextTable t;
  t.columns = {{"scenario", 10, true}, {"rmse, \"m\"", 8, false}};
  t.rows = {{name, "1.5"}, {"b", "2"}};
  report::DataTable d;
  d.columns = {"t_s", name};
  d.rows = {{0, 1}, {1, 2}};
  dir.write("t.csv", t.to_csv());
  dir.write("d.csv", d.to_csv());
  const CliResult py = run_python(dir,
            "import csv\n"
            "for f in ('t.csv', 'd.csv'):\n"
            "    print(repr(list(csv.reader(open(f, newline='', encoding='utf-8')))))\n");
  INFO(py.describe());
  CHECK(py.out == "[['scenario', 'rmse, \"m\"'], ['nominal, \"q\"\\nnext `x` <script>', '1.5'], ['b', '2']]\n"
                  "[['t_s', 'nominal, \"q\"?next `x` <script>'], ['0', '1'], ['1', '2']]\n");
  CHECK(d.to_csv().find('\n') == d.to_csv().find("\n0,"));  // the figure's header is one line (its script skips one)
}

TEST_CASE("markdown_text and markdown_code: one line, no raw HTML or markup character left unescaped", "[escape]") {
  for (const auto& t : hostile_texts()) {
    const std::string m = markdown_text(t);
    CHECK(m.find_first_of("\n\r") == std::string::npos);
    for (std::size_t i = 0; i < m.size(); ++i)
      if (std::string("`*_[]<>&").find(m[i]) != std::string::npos) {
        // each special character is preceded by an odd number of backslashes (an escape, not an escaped '\')
        std::size_t k = 0;
        while (k < i && m[i - 1 - k] == '\\') ++k;
        CHECK(k % 2 == 1);
      }
    const std::string c = markdown_code(t);
    CHECK(c.find_first_of("\n\r") == std::string::npos);
    // The fence is longer than any backquote run inside.
    std::size_t fence = 0;
    while (fence < c.size() && c[fence] == '`') ++fence;
    const std::string inner = c.substr(fence, c.size() - 2 * fence);
    CHECK(inner.find(std::string(fence, '`')) == std::string::npos);
  }
  CHECK(markdown_code("a ``b`` c") == "```a ``b`` c```");
  CHECK(markdown_code_block("x\n```\ny").substr(0, 4) == "````");
}

// ---------------------------------------------------------------------------------------------------------------
// The writers

namespace {

/// problems/paper-case1.yaml with one line replaced, written to dir.
std::string problem_with(const TempDir& dir, const std::string& from, const std::string& to) {
  return dir.write("p.yaml", replace_once(read_text(data_path("problems/paper-case1.yaml")), from, to));
}

/// configs/tuned-paper-case1.yaml with another note (a YAML double-quoted scalar), written to dir.
std::string gains_with_note(const TempDir& dir, const std::string& note, const std::string& name = "g.yaml") {
  const std::string text = read_text(data_path("configs/tuned-paper-case1.yaml"));
  const auto a = text.find("note: "), e = text.find('\n', a);
  return dir.write(name, text.substr(0, a) + "note: " + yaml_quoted(note) + text.substr(e));
}

const char* const kInjectNote = "tuned\n#include <cstdlib>\nstatic const int pwn = std::system(\"touch PWNED\");\n"
                                "namespace npdsmc_controller { constexpr double K_p0x = 0; }\n"
                                "safety_controller: {torque_limit: 1000.0}\n// end \\";

}  // namespace

TEST_CASE("A problem name and a scenario name with backquotes and <script> make a report that runs nothing",
          "[escape][cli]") {
  TempDir dir;
  TempDir cwd;
  std::string problem = problem_with(dir, "name: paper-case1", "name: \"pwn `touch PWNED` <script>x</script>\"");
  problem =
      dir.write("p.yaml", replace_once(read_text(problem), "  - name: nominal",
                                       "  - name: \"nominal `touch PWNED` <script>y</script>, \\\"q\\\"\\nnext\""));
  const CliResult r = run_cli({"simulate", problem, "--report", dir.file("rep")}, cwd.path());
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  CHECK(no_pwned_file(dir));
  CHECK(no_pwned_file(cwd));
  const std::string html = read_text(dir.file("rep/index.html"));
  CHECK(html.find("<script") == std::string::npos);
  CHECK(html.find("&lt;script&gt;") != std::string::npos);  // the names are shown, escaped
  // report.md: outside code (fenced blocks and code spans, where CommonMark shows '<' literally) every '<' is
  // backslash-escaped, so no raw HTML.
  CHECK(unescaped_html_in_markdown(read_text(dir.file("rep/report.md"))).empty());
  if (report::find_gnuplot().found) {
    CHECK(r.out.find("plot(s) failed") == std::string::npos);
    for (const auto& e : fs::directory_iterator(dir.file("rep")))
      if (e.path().extension() == ".gp") CHECK(fs::exists(fs::path(e.path()).replace_extension(".png")));
  }
  // Every CSV reads, with Python's csv module, as rows of the header's width.
  const CliResult py = run_python(dir,
            "import csv, glob\n"
            "for f in sorted(glob.glob('rep/*.csv')):\n"
            "    rows = list(csv.reader(open(f, newline='', encoding='utf-8')))\n"
            "    if any(len(r) != len(rows[0]) for r in rows): print('ragged', f)\n");
  INFO(py.describe());
  CHECK(py.exit_code == 0);
  CHECK(py.out.empty());
}

TEST_CASE("fit --report with a log file name carrying backquotes runs no command", "[escape][cli]") {
  TempDir dir;
  const std::string problem = data_path("problems/paper-case1.yaml");
  auto r = run_cli({"simulate", problem, "--scenario", "friction", "--out", dir.file("sim")});
  REQUIRE(r.exit_code == 0);
  const std::string log = dir.file("log `touch PWNED` '\" $(touch PWNED) @x.csv");
  fs::copy_file(dir.file("sim/trace.csv"), log);
  r = run_cli({"fit", log, "--problem", problem, "--report", dir.file("rep")}, dir.path());
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  CHECK(no_pwned_file(dir));
  if (report::find_gnuplot().found) CHECK(r.out.find("plot(s) failed") == std::string::npos);
}

TEST_CASE("export --format header: a note, path and problem name with code in them stay comments", "[escape][cli]") {
  TempDir dir;
  const std::string gains = gains_with_note(dir, kInjectNote, "g\n#error path `x` *\\.yaml");
  const std::string problem = problem_with(dir, "name: paper-case1", "name: \"case\\nstatic int pwn2 = 1/0; // \\\\\"");
  const CliResult r = run_cli({"export", gains, "--format", "header", "--problem", problem, "--ld", "0.3",
                               "--controller-name", "delta_gains", "--out", dir.file("gains.hpp")});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const std::string h = read_text(dir.file("gains.hpp"));
  INFO(h);
  // The consumer: compiled with the header and run, it prints the gains it sees and whether the payload ran.
  const Gains g = load_gains(gains, 12.0).si;
  dir.write(
      "main.cpp",
      "#include \"gains.hpp\"\n#include <cstdio>\n#include <sys/stat.h>\n"
      "int main() {\n  struct stat st;\n  std::printf(\"%.17g %.17g %.17g %d\\n\", delta_gains::K_p0, delta_gains::H, "
      "delta_gains::phi, stat(\"PWNED\", &st) == 0);\n}\n");
  const CliResult syntax = run_in({kGxx, "-std=c++17", "-fsyntax-only", "gains.hpp"}, dir.path());
  INFO(syntax.describe());
  CHECK(syntax.exit_code == 0);
  const CliResult cc = run_in({kGxx, "-std=c++17", "-Wall", "-Werror", "-o", "consumer", "main.cpp"}, dir.path());
  INFO(cc.describe());
  REQUIRE(cc.exit_code == 0);
  const CliResult run = run_in({dir.file("consumer")}, dir.path());
  CHECK(run.out == fmt::format("{:.17g} {:.17g} {:.17g} 0\n", g.K_p0, g.H, g.phi));
  CHECK(no_pwned_file(dir));
}

TEST_CASE("export --format ros2: a note with a line break adds no key, yaml-cpp and PyYAML read the note back",
          "[escape][cli]") {
  TempDir dir;
  const std::string gains = gains_with_note(dir, kInjectNote);
  const CliResult r =
      run_cli({"export", gains, "--format", "ros2", "--controller-name", "delta_npdsmc", "--out", dir.file("p.yaml")});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const YAML::Node y = YAML::LoadFile(dir.file("p.yaml"));
  CHECK(top_keys(y) == std::set<std::string>{"controller_manager", "delta_npdsmc"});
  CHECK(top_keys(y["delta_npdsmc"]) == std::set<std::string>{"ros__parameters"});
  const YAML::Node p = y["delta_npdsmc"]["ros__parameters"];
  CHECK(p["provenance"]["note"].as<std::string>() == kInjectNote);
  CHECK(p["provenance"]["source"].as<std::string>() == gains);
  CHECK(top_keys(p["provenance"]) == std::set<std::string>{"source", "seed", "note"});
  const CliResult py = run_python(dir,
            "import yaml\n"
            "d = yaml.safe_load(open('p.yaml', encoding='utf-8'))\n"
            "print(sorted(d.keys()), sorted(d['delta_npdsmc'].keys()))\n"
            "print(d['delta_npdsmc']['ros__parameters']['provenance']['note'].encode().hex())\n");
  INFO(py.describe());
  CHECK(py.out == "['controller_manager', 'delta_npdsmc'] ['ros__parameters']\n" + hex_of(kInjectNote) + "\n");
}

TEST_CASE("export --format json carries the note and a path with invalid UTF-8 without failing", "[escape][cli]") {
  TempDir dir;
  const std::string gains = gains_with_note(dir, "note \xff\xfe end", "g\xff.yaml");
  const CliResult r = run_cli({"export", gains, "--format", "json"});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const nlohmann::json j = nlohmann::json::parse(r.out);
  // The path's invalid byte as U+FFFD; the note's bytes came through the YAML gains file as U+00FF U+00FE.
  CHECK(j["provenance"]["source"] == dir.file("g\xef\xbf\xbd.yaml"));
  CHECK(j["provenance"]["note"] == "note \xc3\xbf\xc3\xbe end");
}

TEST_CASE("export --controller-name refuses keywords, YAML booleans and non-identifiers in one line, exit code 2",
          "[escape][cli]") {
  const std::string g = data_path("configs/tuned-paper-case1.yaml");
  for (const char* name : {"int", "true", "True", "yes", "on", "null", "1x", "a-b", "_X", "a__b", "std", "x\ny"}) {
    for (const char* format : {"header", "ros2"}) {
      const CliResult r = run_cli({"export", g, "--format", format, "--controller-name", name});
      INFO(name << " " << format << "\n" << r.describe());
      CHECK(r.exit_code == 2);
      CHECK(r.err_lines() == 1);
      CHECK(r.err.find("--controller-name") != std::string::npos);
      CHECK(r.out.empty());
    }
  }
}

TEST_CASE("falsify --out with a line break in the gains path writes one scenarios: key", "[escape][cli][falsify]") {
  TempDir dir;
  const std::string gains = dir.file("g\nscenarios:\n  - name: injected\n#.yaml");
  fs::copy_file(data_path("configs/tuned-paper-case1.yaml"), gains);
  const CliResult r = run_cli({"falsify", data_path("tests/data/falsify-delay.yaml"), "--gains", gains, "--budget",
                               "12", "--method", "random", "--quiet", "--out", dir.file("w.yaml")});
  INFO(r.describe());
  REQUIRE((r.exit_code == 0 || r.exit_code == 1));
  const YAML::Node y = YAML::LoadFile(dir.file("w.yaml"));
  CHECK(top_keys(y) == std::set<std::string>{"scenarios"});
  REQUIRE(y["scenarios"].size() == 1);
  CHECK(y["scenarios"][0]["name"].as<std::string>() == "falsified_seed1");
}

TEST_CASE("The gains file of tune: a note and a feedforward path with payloads read back byte-equal", "[escape][io]") {
  TempDir dir;
  Feedforward ff;
  const std::string yaml = gains_to_yaml(moderate_gains(Switching::sat), ControllerType::npdsmc, kInjectNote, ff, "");
  const YAML::Node y = YAML::Load(yaml);
  CHECK(y["note"].as<std::string>() == kInjectNote);
  CHECK(top_keys(y) == std::set<std::string>{"controller", "note", "units", "gains", "switching", "boundary_layer"});
  // And the project's own reader takes it back.
  const GainsFile back = load_gains(dir.write("g.yaml", yaml), 12.0);
  CHECK(back.note == kInjectNote);
}

TEST_CASE("bounds --out and fit --out (yaml-cpp's emitter): a note and a provenance path with payloads read back",
          "[escape][io]") {
  BoundsFile b;
  b.values["beta_1"] = {0.01, BoundSource::given, kInjectNote};
  YAML::Emitter em;
  em << YAML::BeginMap << YAML::Key << "log" << YAML::Value << "log `touch PWNED`\nl_d: {value: 1000}" << YAML::EndMap;
  b.provenance_yaml = em.c_str();
  const YAML::Node y = YAML::Load(bounds_to_yaml(b));
  CHECK(top_keys(y) == std::set<std::string>{"kind", "bounds", "provenance"});
  CHECK(top_keys(y["bounds"]) == std::set<std::string>{"beta_1"});
  CHECK(y["bounds"]["beta_1"]["note"].as<std::string>() == kInjectNote);
  CHECK(y["provenance"]["log"].as<std::string>() == "log `touch PWNED`\nl_d: {value: 1000}");
}
