#pragma once
// Reports: a Document of sections (paragraphs, lists, tables, figures, preformatted text) written into a
// folder as index.html (offline and self-contained: inline CSS, no scripts, no fonts, images by relative path)
// and report.md with the same content, plus NAME.csv / NAME.gp / NAME.png per figure and NAME.csv per table.
//
// Tables are TextTable values: the console prints TextTable::to_text() and the report renders the same cells, so
// a number in the report is character for character the number on the console (one formatting, two renderings).

#include <deltatune/report/plot.hpp>

#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace deltatune::report {

/// A table whose cells are already formatted text. to_text() is the console layout: each cell padded to its
/// column's width (right-aligned unless `left`), preceded by the column's separator; width 0 = no padding.
struct TextTable {
  struct Column {
    // A constructor rather than an aggregate: {"RMSE [mm]", 12} and {"rmse", 12, false, " ", "rmse_mm"} both work.
    Column(std::string header_ = {}, int width_ = 0, bool left_ = false, std::string sep_ = " ", std::string csv_ = {})
        : header(std::move(header_)), width(width_), left(left_), sep(std::move(sep_)), csv(std::move(csv_)) {}
    std::string header;
    int width = 0;
    bool left = false;
    std::string sep = " ";  ///< printed before the cell (the first column's is usually the indent)
    /// The CSV header, for a value column with its unit ("rmse_mm", "peak_torque_Nm"); empty = the console header.
    /// A right-aligned column with a csv name is a value column: its CSV cells are numbers only, the cell's leading
    /// number ("+3.4" -> 3.4), empty when it has none ("-", "unknown", "infeasible").
    std::string csv;
  };
  std::string name;     ///< file stem of its CSV in a report (empty: no CSV)
  std::string caption;  ///< shown above the table in a report
  std::vector<Column> columns;
  std::vector<std::vector<std::string>> rows;  ///< each row has columns.size() cells
  bool show_header = true;                     ///< print the header line on the console

  /// The console text, one line per row (and the header first when show_header), each ending with '\n'. Every
  /// column but the last is at least as wide as its widest cell, so long names keep the columns aligned.
  std::string to_text() const;
  /// CSV of the cells (header first, every cell trimmed, quoted when it contains a comma or quote); value columns
  /// (Column::csv) as plain numbers, so pandas and spreadsheets read them as floats.
  std::string to_csv() const;
};

struct Paragraph {
  std::string text;
};
struct BulletList {
  std::vector<std::string> items;
};
/// Preformatted text (a console excerpt, a command to run).
struct Preformatted {
  std::string text;
};
using Block = std::variant<Paragraph, BulletList, Preformatted, TextTable, Figure>;

struct Section {
  std::string heading;
  std::vector<Block> blocks;
  Section& paragraph(std::string text);
  Section& list(std::vector<std::string> items);
  Section& pre(std::string text);
  Section& table(TextTable t);
  Section& figure(Figure f);
};

struct Document {
  std::string title;
  std::string command;  ///< the command line that made the report (shown at the top)
  /// The warnings the command printed (stderr, "deltatune CMD: warning: ..."), the same text, shown at the top under
  /// "Warnings" so a report read later carries them.
  std::vector<std::string> warnings;
  std::vector<Section> sections;
  Section& add_section(std::string heading);
};

struct ReportOptions {
  std::string gnuplot = "gnuplot";  ///< executable name (searched on PATH) or path; see find_gnuplot
  bool plots = true;                ///< false: write data and scripts only (the report says plots were not requested)
};

/// What write_report did: the files, and whether the plots were made.
struct ReportSummary {
  std::string dir;
  std::vector<std::string> files;  ///< names written, relative to dir
  int figures = 0;                 ///< figures in the document
  int plots_made = 0;              ///< PNGs made
  bool plots_skipped = false;      ///< no PNG was attempted (gnuplot missing or plots off)
  std::string plot_note;           ///< e.g. "plots skipped: gnuplot not found: no executable 'gnuplot' on PATH"
  std::vector<std::string> plot_errors;  ///< "NAME: reason" per figure gnuplot failed on
  /// One line for the console: "Report: DIR/index.html and DIR/report.md (9 figures, 9 plots made)", followed by
  /// "; plots skipped: ..." or "; N plot(s) failed: ..." when that happened.
  std::string console_line() const;
};

/// The file write_report puts in every report folder first: a folder holding it was made by deltatune, and a later
/// report may overwrite it.
inline constexpr const char* kReportMarker = ".deltatune-report";

/// Creates dir (and parents) if needed and checks that it is a writable folder; throws std::invalid_argument with
/// "DIR: cannot create or write to this folder (reason)" otherwise. Call it before the expensive work.
void check_report_dir(const std::string& dir);

/// True when dir exists, holds entries, and has no kReportMarker: a folder of the user's that a report would
/// overwrite files in (index.html, metrics.csv, ...).
bool is_foreign_folder(const std::string& dir);

/// Writes kReportMarker, every figure's CSV and script, every named table's CSV, draws the figures with gnuplot when it
/// is found, then index.html and report.md (which show each figure that was drawn and say why one was not). Throws
/// std::invalid_argument for an invalid figure (a programming error) and std::runtime_error naming the file when a file
/// cannot be written. A missing or failing gnuplot is reported in the summary, not thrown.
ReportSummary write_report(const Document& doc, const std::string& dir, const ReportOptions& options);

/// Figure name -> whether its PNG exists, used by the two renderers.
struct FigureState {
  std::string name;
  bool made = false;
  std::string why_not;  ///< when not made
};

/// The two renderings (write_report calls them; exposed for tests). plot_note is printed at the top.
std::string to_html(const Document& doc, const std::vector<FigureState>& figures, const std::string& plot_note);
std::string to_markdown(const Document& doc, const std::vector<FigureState>& figures, const std::string& plot_note);

}  // namespace deltatune::report
