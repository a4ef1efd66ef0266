#include <deltatune/report/report.hpp>

#include <deltatune/base/escape.hpp>
#include <deltatune/io/problem_io.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <unistd.h>

namespace fs = std::filesystem;

namespace deltatune::report {

// ---------------------------------------------------------------------------------------------------------------
// TextTable

namespace {

std::string pad(const std::string& s, int width, bool left) {
  const int n = static_cast<int>(s.size());
  if (width <= n) return s;
  return left ? s + std::string(width - n, ' ') : std::string(width - n, ' ') + s;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(' ');
  if (a == std::string::npos) return {};
  const auto b = s.find_last_not_of(' ');
  return s.substr(a, b - a + 1);
}

}  // namespace

/// The leading number of a cell as printed, without a leading '+' ("+3.59e+03 %" -> "3.59e+03", "1.2e-03 m" ->
/// "1.2e-03"), or "" when it starts with none or is not finite.
std::string leading_number(const std::string& cell) {
  const std::string t = trim(cell);
  if (t.empty()) return {};
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (end == t.c_str() || !std::isfinite(v)) return {};
  const std::size_t n = static_cast<std::size_t>(end - t.c_str());
  return t[0] == '+' ? t.substr(1, n - 1) : t.substr(0, n);
}

std::string TextTable::to_text() const {
  std::string out;
  std::vector<int> w(columns.size());
  for (std::size_t i = 0; i < columns.size(); ++i) {
    w[i] = columns[i].width;
    if (i + 1 == columns.size()) break;  // the last column is not padded
    if (show_header) w[i] = std::max(w[i], static_cast<int>(columns[i].header.size()));
    for (const auto& r : rows)
      if (i < r.size()) w[i] = std::max(w[i], static_cast<int>(r[i].size()));
  }
  auto line = [&](auto cell) {
    std::string l;
    for (std::size_t i = 0; i < columns.size(); ++i) l += columns[i].sep + pad(cell(i), w[i], columns[i].left);
    l.erase(l.find_last_not_of(' ') + 1);  // no trailing blanks (a left-aligned last column pads to its width)
    out += l + "\n";
  };
  if (show_header) line([&](std::size_t i) { return columns[i].header; });
  for (const auto& r : rows) line([&](std::size_t i) { return i < r.size() ? r[i] : std::string(); });
  return out;
}

std::string TextTable::to_csv() const {
  std::string out;
  // (Appending in steps: GCC 12 warns falsely (-Wrestrict) on `const char* + std::string` here.)
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (i) out += ',';
    out += csv_field(columns[i].csv.empty() ? trim(columns[i].header) : columns[i].csv);
  }
  out += "\n";
  for (const auto& r : rows) {
    for (std::size_t i = 0; i < r.size(); ++i) {
      if (i) out += ',';
      const bool value = i < columns.size() && !columns[i].csv.empty() && !columns[i].left;
      out += value ? leading_number(r[i]) : csv_field(trim(r[i]));
    }
    out += "\n";
  }
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// Document

Section& Section::paragraph(std::string text) {
  blocks.emplace_back(Paragraph{std::move(text)});
  return *this;
}
Section& Section::list(std::vector<std::string> items) {
  blocks.emplace_back(BulletList{std::move(items)});
  return *this;
}
Section& Section::pre(std::string text) {
  blocks.emplace_back(Preformatted{std::move(text)});
  return *this;
}
Section& Section::table(TextTable t) {
  blocks.emplace_back(std::move(t));
  return *this;
}
Section& Section::figure(Figure f) {
  blocks.emplace_back(std::move(f));
  return *this;
}
Section& Document::add_section(std::string heading) {
  sections.push_back(Section{std::move(heading), {}});
  return sections.back();
}

std::string ReportSummary::console_line() const {
  std::string s = fmt::format("Report: {}/index.html and {}/report.md ({} figure{}, {} plot{} made)", dir, dir, figures,
                              figures == 1 ? "" : "s", plots_made, plots_made == 1 ? "" : "s");
  if (plots_skipped) s += "; " + plot_note;
  else if (!plot_errors.empty()) {
    s += fmt::format("; {} plot(s) failed: {}", plot_errors.size(), plot_errors.front());
    if (plot_errors.size() > 1) s += fmt::format(" (and {} more, listed in the report)", plot_errors.size() - 1);
  }
  return s;
}

void check_report_dir(const std::string& dir) {
  std::error_code ec;
  if (dir.empty()) throw std::invalid_argument("(empty): expected a folder name");
  fs::create_directories(dir, ec);
  if (ec) throw std::invalid_argument(fmt::format("{}: cannot create or write to this folder ({})", dir, ec.message()));
  if (!fs::is_directory(dir, ec))
    throw std::invalid_argument(fmt::format("{}: cannot create or write to this folder (not a folder)", dir));
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    throw std::invalid_argument(fmt::format("{}: cannot create or write to this folder (not writable)", dir));
}

bool is_foreign_folder(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec) || fs::is_empty(dir, ec)) return false;
  return !fs::exists(fs::path(dir) / kReportMarker, ec);
}

// ---------------------------------------------------------------------------------------------------------------
// Rendering

namespace {

/// Escaped HTML text in which `code` spans (backtick pairs) become <code> elements, as in the Markdown version.
std::string html_inline(const std::string& s) {
  std::string o;
  std::size_t pos = 0;
  for (;;) {
    const auto a = s.find('`', pos);
    const auto b = a == std::string::npos ? a : s.find('`', a + 1);
    if (b == std::string::npos) {
      o += html_escape(s.substr(pos));
      return o;
    }
    o += html_escape(s.substr(pos, a - pos)) + "<code>" + html_escape(s.substr(a + 1, b - a - 1)) + "</code>";
    pos = b + 1;
  }
}

/// Markdown text in which `code` spans (backtick pairs) stay code spans, as in the HTML version; the text around
/// them and in them is escaped (markdown_text, markdown_code), so no input text becomes markup or raw HTML.
std::string md_text(const std::string& s) {
  std::string o;
  std::size_t pos = 0;
  for (;;) {
    const auto a = s.find('`', pos);
    const auto b = a == std::string::npos ? a : s.find('`', a + 1);
    if (b == std::string::npos) return o + markdown_text(s.substr(pos));
    o += markdown_text(s.substr(pos, a - pos)) + markdown_code(s.substr(a + 1, b - a - 1));
    pos = b + 1;
  }
}

/// A table cell: no raw HTML, entity or code span, no '|' (it would end the cell), one line. Emphasis characters
/// stay (cells hold K_pmin, payload_30g: in a cell they are plain text to every renderer the reports target).
std::string md_cell(const std::string& s) {
  std::string o, one_line = s;
  for (char& c : one_line) c = c == '\n' || c == '\r' ? ' ' : c;
  for (char c : printable_label(one_line)) {
    if (c == '|' || c == '<' || c == '>' || c == '&' || c == '`' || c == '\\') o += '\\';
    o += c;
  }
  return o;
}

const FigureState* state_of(const std::vector<FigureState>& st, const std::string& name) {
  for (const auto& f : st)
    if (f.name == name) return &f;
  return nullptr;
}

std::string anchor(const std::string& heading) {
  std::string a;
  for (char c : heading) {
    if (std::isalnum(static_cast<unsigned char>(c)))
      a += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    else if (!a.empty() && a.back() != '-') a += '-';
  }
  while (!a.empty() && a.back() == '-') a.pop_back();
  return a.empty() ? "section" : a;
}

constexpr const char* kCss =
    "body{font-family:sans-serif;max-width:1000px;margin:1.5em auto;padding:0 1em;color:#222;line-height:1.4}"
    "h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.8em}"
    "table{border-collapse:collapse;font-family:monospace;font-size:.9em;margin:.5em 0}"
    "th,td{border:1px solid #ccc;padding:2px 8px;text-align:right;white-space:nowrap}"
    "th.l,td.l{text-align:left;white-space:normal}thead th{background:#f0f0f0}"  // text cells wrap, numbers do not
    "figure{margin:1.2em 0}img{max-width:100%;height:auto;border:1px solid #ddd}"
    "figcaption{font-size:.9em;color:#444;margin-top:.3em}"
    ".note{background:#fff4e0;border-left:4px solid #e89a00;padding:.5em 1em}"
    "pre{background:#f6f6f6;padding:.6em;overflow-x:auto;font-size:.85em}"
    "code{background:#f6f6f6;padding:0 .2em}.caption{font-weight:bold;margin-bottom:.2em}";

}  // namespace

std::string to_html(const Document& doc, const std::vector<FigureState>& figures, const std::string& plot_note) {
  std::string h;
  h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  h += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  h += "<title>" + html_escape(doc.title) + "</title>\n<style>" + kCss + "</style>\n</head>\n<body>\n";
  h += "<h1>" + html_escape(doc.title) + "</h1>\n";
  if (!doc.command.empty()) h += "<p>Made by <code>" + html_escape(doc.command) + "</code></p>\n";
  if (!plot_note.empty()) h += "<p class=\"note\">" + html_inline(plot_note) + "</p>\n";
  if (!doc.warnings.empty()) {
    h += "<div class=\"note\" id=\"warnings\"><b>Warnings</b> (as the command printed them):\n<ul>\n";
    for (const auto& w : doc.warnings) h += "<li>" + html_inline(w) + "</li>\n";
    h += "</ul></div>\n";
  }
  if (doc.sections.size() > 1) {
    h += "<p>Contents: ";
    for (std::size_t i = 0; i < doc.sections.size(); ++i)
      h += fmt::format("{}<a href=\"#{}\">{}</a>", i ? " &middot; " : "", anchor(doc.sections[i].heading),
                       html_escape(doc.sections[i].heading));
    h += "</p>\n";
  }
  int fig_no = 0;
  for (const auto& sec : doc.sections) {
    h += fmt::format("<h2 id=\"{}\">{}</h2>\n", anchor(sec.heading), html_escape(sec.heading));
    for (const auto& b : sec.blocks) {
      if (const auto* p = std::get_if<Paragraph>(&b)) {
        h += "<p>" + html_inline(p->text) + "</p>\n";
      } else if (const auto* l = std::get_if<BulletList>(&b)) {
        h += "<ul>\n";
        for (const auto& it : l->items) h += "<li>" + html_inline(it) + "</li>\n";
        h += "</ul>\n";
      } else if (const auto* pr = std::get_if<Preformatted>(&b)) {
        h += "<pre>" + html_escape(pr->text) + "</pre>\n";
      } else if (const auto* t = std::get_if<TextTable>(&b)) {
        if (!t->caption.empty()) h += "<p class=\"caption\">" + html_escape(t->caption) + "</p>\n";
        h += "<table>\n<thead><tr>";
        for (const auto& c : t->columns)
          h += fmt::format("<th{}>{}</th>", c.left ? " class=\"l\"" : "", html_escape(trim(c.header)));
        h += "</tr></thead>\n<tbody>\n";
        for (const auto& r : t->rows) {
          h += "<tr>";
          for (std::size_t i = 0; i < t->columns.size(); ++i)
            h += fmt::format("<td{}>{}</td>", t->columns[i].left ? " class=\"l\"" : "",
                             html_escape(i < r.size() ? trim(r[i]) : std::string()));
          h += "</tr>\n";
        }
        h += "</tbody>\n</table>\n";
        if (!t->name.empty()) h += fmt::format("<p>Table data: <a href=\"{0}.csv\">{0}.csv</a></p>\n", t->name);
      } else if (const auto* f = std::get_if<Figure>(&b)) {
        ++fig_no;
        const FigureState* st = state_of(figures, f->name);
        const std::string links = fmt::format(
            "Data: <a href=\"{0}.csv\">{0}.csv</a>, gnuplot script: <a href=\"{0}.gp\">{0}.gp</a>.", f->name);
        if (st && st->made) {
          h += fmt::format("<figure id=\"fig-{}\">\n<img src=\"{}.png\" alt=\"{}\">\n", f->name, f->name,
                           html_escape(f->title));
          h += fmt::format("<figcaption><b>Figure {}.</b> {}. {}. {}</figcaption>\n</figure>\n", fig_no,
                           html_escape(f->title), html_inline(f->caption), links);
        } else {
          h += fmt::format("<div class=\"note\" id=\"fig-{}\"><b>Figure {}</b> ({}) not drawn: {}. {}</div>\n", f->name,
                           fig_no, html_escape(f->title), html_escape(st ? st->why_not : "unknown"), links);
        }
      }
    }
  }
  h += "</body>\n</html>\n";
  return h;
}

std::string to_markdown(const Document& doc, const std::vector<FigureState>& figures, const std::string& plot_note) {
  std::string m;
  m += "# " + md_text(doc.title) + "\n\n";
  if (!doc.command.empty()) m += "Made by " + markdown_code(doc.command) + "\n\n";
  if (!plot_note.empty()) m += "> " + md_text(plot_note) + "\n\n";
  if (!doc.warnings.empty()) {
    m += "**Warnings** (as the command printed them):\n\n";
    for (const auto& w : doc.warnings) m += "- " + md_text(w) + "\n";
    m += "\n";
  }
  int fig_no = 0;
  for (const auto& sec : doc.sections) {
    m += "## " + md_text(sec.heading) + "\n\n";
    for (const auto& b : sec.blocks) {
      if (const auto* p = std::get_if<Paragraph>(&b)) {
        m += md_text(p->text) + "\n\n";
      } else if (const auto* l = std::get_if<BulletList>(&b)) {
        for (const auto& it : l->items) m += "- " + md_text(it) + "\n";
        m += "\n";
      } else if (const auto* pr = std::get_if<Preformatted>(&b)) {
        m += markdown_code_block(pr->text) + "\n";
      } else if (const auto* t = std::get_if<TextTable>(&b)) {
        if (!t->caption.empty()) m += "**" + md_text(t->caption) + "**\n\n";
        m += "|";
        for (const auto& c : t->columns) {
          m += ' ';
          m += md_cell(trim(c.header));
          m += " |";
        }
        m += "\n|";
        for (const auto& c : t->columns) m += c.left ? ":---|" : "---:|";
        m += "\n";
        for (const auto& r : t->rows) {
          m += "|";
          for (std::size_t i = 0; i < t->columns.size(); ++i) {
            m += ' ';
            m += md_cell(i < r.size() ? trim(r[i]) : std::string());
            m += " |";
          }
          m += "\n";
        }
        m += "\n";
        if (!t->name.empty()) m += fmt::format("Table data: [{0}.csv]({0}.csv)\n\n", t->name);
      } else if (const auto* f = std::get_if<Figure>(&b)) {
        ++fig_no;
        const FigureState* st = state_of(figures, f->name);
        const std::string links = fmt::format("Data: [{0}.csv]({0}.csv), gnuplot script: [{0}.gp]({0}.gp).", f->name);
        if (st && st->made) {
          m += fmt::format("![{}]({}.png)\n\n", md_cell(f->title), f->name);
          m += fmt::format("*Figure {}.* {}. {}. {}\n\n", fig_no, md_text(f->title), md_text(f->caption), links);
        } else {
          m += fmt::format("> **Figure {}** ({}) not drawn: {}. {}\n\n", fig_no, md_text(f->title),
                           md_text(st ? st->why_not : "unknown"), links);
        }
      }
    }
  }
  return m;
}

// ---------------------------------------------------------------------------------------------------------------
// Writing

ReportSummary write_report(const Document& doc, const std::string& dir, const ReportOptions& options) {
  ReportSummary sum;
  sum.dir = dir;
  check_report_dir(dir);
  auto write = [&](const std::string& name, const std::string& text) {
    try {
      write_file_atomic((fs::path(dir) / name).string(), text);
    } catch (const OutputError&) {
      throw;  // a full disk or a refused file: not bad input
    } catch (const std::exception& e) {
      throw std::runtime_error(e.what());
    }
    sum.files.push_back(name);
  };
  // First, so that even a report cut short by a full disk is known as deltatune's the next time.
  write(kReportMarker,
        "This folder was written by deltatune --report: a later --report into it may overwrite its files.\n");

  std::vector<const Figure*> figs;
  for (const auto& sec : doc.sections)
    for (const auto& b : sec.blocks) {
      if (const auto* f = std::get_if<Figure>(&b)) {
        std::string err;
        if (!is_valid(*f, &err)) throw std::invalid_argument(err);
        for (const Figure* g : figs)
          if (g->name == f->name) throw std::invalid_argument(fmt::format("figure '{}' appears twice", f->name));
        figs.push_back(f);
      } else if (const auto* t = std::get_if<TextTable>(&b)) {
        if (!t->name.empty()) write(t->name + ".csv", t->to_csv());
      }
    }
  sum.figures = static_cast<int>(figs.size());
  for (const Figure* f : figs) {
    write(f->name + ".csv", f->data.to_csv());
    write(f->name + ".gp", gnuplot_script(*f));
  }

  Gnuplot gp;
  if (!options.plots) {
    gp.reason = "plots not requested";
  } else if (!figs.empty()) {
    gp = find_gnuplot(options.gnuplot);
  }
  std::vector<FigureState> states;
  for (const Figure* f : figs) {
    FigureState st{f->name, false, {}};
    if (gp.found) {
      const PlotOutcome o = run_gnuplot(gp, dir, f->name);
      st.made = o.made;
      st.why_not = o.error;
      if (o.made) {
        ++sum.plots_made;
        sum.files.push_back(f->name + ".png");
      } else {
        sum.plot_errors.push_back(f->name + ": " + o.error);
      }
    } else {
      st.why_not = "plots skipped: " + gp.reason;
    }
    states.push_back(st);
  }
  std::string top;  // the note at the top of index.html and report.md
  if (!figs.empty() && !gp.found) {
    sum.plots_skipped = true;
    sum.plot_note = "plots skipped: " + gp.reason;
    top = sum.plot_note + ". The data (NAME.csv) and gnuplot script (NAME.gp) of every figure are in this folder: with "
                          "gnuplot installed, `gnuplot NAME.gp` here draws NAME.png.";
  } else if (!sum.plot_errors.empty()) {
    sum.plot_note = fmt::format("{} of {} plots failed", sum.plot_errors.size(), figs.size());
    top = fmt::format("{} (made with {}); each figure says why.", sum.plot_note, gp.version);
  } else if (!figs.empty()) {
    top = fmt::format("{} figures drawn with {}; the CSV data and the gnuplot script of each sit beside its PNG.",
                      sum.plots_made, gp.version);
  }
  write("index.html", to_html(doc, states, top));
  write("report.md", to_markdown(doc, states, top));
  return sum;
}

}  // namespace deltatune::report
