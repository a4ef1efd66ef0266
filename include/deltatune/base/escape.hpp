#pragma once
// Text that crosses into another language. Names, notes and paths come from input files and the command line; the
// writers put them into gnuplot scripts, C++ headers, YAML, HTML, Markdown and CSV. Each target has ONE function
// here, and its rule is written above it: no input text may end a string, a comment or a line of the target, or
// reach a part of it that the target expands or runs. The identifier checks refuse (they do not repair): a name
// that is not one is the user's to change.

#include <string>
#include <string_view>

namespace deltatune {

/// `text` as shown in a single line of any target: printable ASCII and well-formed UTF-8 (printable code points)
/// kept, every other byte replaced by '?'. A line break is a byte like any other here (replaced).
std::string printable_label(std::string_view text);

/// `text` as one line on a terminal (an error message): every control byte (below 0x20, and 0x7f: a line break, a
/// bell, ESC from a key or value of an input file) becomes \\xNN, so the message stays on one line and cannot
/// drive the terminal.
std::string terminal_line(std::string_view text);

// ---------------------------------------------------------------------------------------------------------------
// gnuplot 5

/// A gnuplot string expression that evaluates to `text` and expands nothing. gnuplot runs `...` (backquotes) as
/// a shell command outside strings AND inside double-quoted strings, and substitutes @name macros outside
/// strings; a single-quoted string is taken literally, with no escape sequences (checked with gnuplot 5.4). So
/// every run of text is single-quoted, and a quote or a line break (which a single-quoted string cannot hold;
/// gnuplot 5.4 also misreads its '' escape at the start of a string) is gnuplot's constant "'" or "\n" between
/// the runs, joined by '.': 'it'."'".'s'."\n".'line 2'. Other bytes go through printable_label. Usable wherever
/// gnuplot takes a string expression: titles, labels, tic labels, file names.
std::string gnuplot_string(std::string_view text);

/// Text for a gnuplot `#` comment: one line. gnuplot continues a comment to the next line when it ends with a
/// backslash, so besides line breaks and control bytes, every backslash is written as \x5c; other bytes that are
/// not printable ASCII or well-formed UTF-8 are written as \xNN.
std::string gnuplot_comment(std::string_view text);

// ---------------------------------------------------------------------------------------------------------------
// C++

/// Text for a C++ `//` or `/* */` comment: one line, pure ASCII. A line break ends a `//` comment (what follows
/// is compiled); a backslash before the line end splices the next line into the comment (also with spaces in
/// between, for GCC); `*/` ends a block comment; `??/` is the backslash trigraph before C++17. So: every byte
/// outside printable ASCII and every backslash is written as \xNN, the '/' of "*/" as \x2f and the second '?'
/// of "??" as \x3f.
std::string cpp_comment(std::string_view text);

/// Whether `name` can be a C++ identifier of ours (a namespace name at global scope): [A-Za-z_][A-Za-z0-9_]*,
/// not a C++20 keyword or alternative token (int, true, and, ...), not reserved to the implementation (a leading
/// '_' at global scope, "__" anywhere), not std or posix. When not, `why` (if given) says which rule it breaks.
bool is_cpp_identifier(std::string_view name, std::string* why = nullptr);

// ---------------------------------------------------------------------------------------------------------------
// YAML (1.1 and 1.2 readers: yaml-cpp, PyYAML, ROS 2)

/// A YAML double-quoted scalar that reads back as `text`. Inside double quotes YAML processes escapes, so '"'
/// and '\' are escaped; a raw line break would be folded into a space, so \n, \r and \t are written as escapes,
/// and every other byte that is not printable (C0 controls, DEL) as \xNN. Non-printable code points (C1
/// controls, U+2028/U+2029 which YAML 1.1 reads as line breaks, U+FEFF, U+FFFE/F) as \uNNNN; other well-formed
/// UTF-8 is kept and reads back byte-equal. A byte of invalid UTF-8 is written as \xNN, which YAML reads as the
/// code point U+00NN (the closest a UTF-8 YAML file can carry).
std::string yaml_quoted(std::string_view text);

/// Text for a YAML `#` comment: one line. A comment runs to the line break (\n, \r, and in YAML 1.1 also U+0085,
/// U+2028, U+2029); all of those, other control bytes and invalid UTF-8 are written as \xNN per byte.
std::string yaml_comment(std::string_view text);

/// Whether `name` can be written as a plain (unquoted) YAML key that every YAML reader reads back as that string:
/// [A-Za-z_][A-Za-z0-9_]* (also a ROS 2 node name) and none of the words YAML 1.1 or 1.2 read as a boolean or
/// null in any letter case (true, false, yes, no, on, off, y, n, null). When not, `why` says why.
bool is_yaml_plain_key(std::string_view name, std::string* why = nullptr);

// ---------------------------------------------------------------------------------------------------------------
// HTML, Markdown, CSV

/// HTML text or a double- or single-quoted attribute value: & < > " ' as character references. (Bytes are kept:
/// the documents are UTF-8 and a browser shows invalid UTF-8 as U+FFFD; nothing else is markup.)
std::string html_escape(std::string_view text);

/// Markdown (CommonMark) inline text that shows as `text` and is no markup: the characters that start emphasis,
/// links, raw HTML, entities or code spans (\ ` * _ [ ] < > &) backslash-escaped, and line breaks (which could
/// start a heading, list or HTML block) as spaces; other bytes via printable_label. (In a table cell, '|' too.)
std::string markdown_text(std::string_view text);

/// A Markdown code span showing `text` literally: fenced by one backquote more than its longest run of them
/// (padded with a space when it starts or ends with one), on one line.
std::string markdown_code(std::string_view text);

/// A Markdown fenced code block for `text` (any number of lines): the fence is one backquote longer than any run
/// of backquotes in the text, at least three, so no line of the text can close it.
std::string markdown_code_block(std::string_view text, std::string_view info = "text");

/// One RFC 4180 CSV field: as it is when it holds no comma, double quote, CR or LF; else double-quoted with each
/// quote doubled (a line break inside the quotes stays part of the field).
std::string csv_field(std::string_view text);

}  // namespace deltatune
