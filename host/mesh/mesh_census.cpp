// The census of a mesh file (host/mesh/mesh_census.h): OBJ, OFF, PLY and STL counted from
// their bytes.
#include "host/mesh/mesh_census.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace prt {
namespace {

// ---------------------------------------------------------------------------------------------
// Text helpers

bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

// Whitespace-separated tokens of one line.
std::vector<std::string_view> tokens_of(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_space(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !is_space(line[i])) ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
  return out;
}

// Splits text into lines (without the terminator; '\r' of CRLF files is removed by trim).
class Lines {
 public:
  explicit Lines(std::string_view text) : text_(text) {}
  // The next line, or nullopt at the end. `number` is 1-based.
  std::optional<std::string_view> next() {
    if (pos_ >= text_.size()) return std::nullopt;
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    std::string_view line = text_.substr(pos_, end - pos_);
    pos_ = end + 1;
    ++number_;
    return line;
  }
  // The next line that is neither blank nor a '#' comment, trimmed.
  std::optional<std::string_view> next_content() {
    while (auto line = next()) {
      std::string_view t = trim(*line);
      if (!t.empty() && t[0] != '#') return t;
    }
    return std::nullopt;
  }
  std::size_t number() const { return number_; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t number_ = 0;
};

// A number as the file spells it, NaN and infinity included (std::from_chars accepts "nan",
// "inf", "infinity"; a leading '+' is allowed in mesh files but not by from_chars).
std::optional<double> parse_real(std::string_view token) {
  if (!token.empty() && token[0] == '+') token.remove_prefix(1);
  double value = 0.0;
  const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  if (ptr == token.data()) return std::nullopt;
  // Out of double's range: strtod tells overflow ("1e999", +-HUGE_VAL, which the caller takes
  // as infinite) from underflow ("1e-999", 0 or a denormal, a legitimate tiny coordinate).
  if (ec == std::errc::result_out_of_range)
    return std::strtod(
        std::string(token.substr(0, static_cast<std::size_t>(ptr - token.data()))).c_str(),
        nullptr);
  if (ec != std::errc()) return std::nullopt;
  return value;
}

std::optional<std::int64_t> parse_integer(std::string_view token) {
  if (!token.empty() && token[0] == '+') token.remove_prefix(1);
  std::int64_t value = 0;
  const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  if (ec != std::errc() || ptr != token.data() + token.size()) return std::nullopt;
  return value;
}

// A number that is the whole token, as C++ streams read one (OpenMesh's OFF and PLY readers):
// a token with anything after its number ("0x", "-0+5") puts such a stream in a failed state,
// after which OpenMesh's readers go on with stale counts.
std::optional<double> parse_whole_real(std::string_view token) {
  const std::string_view t = token.substr(!token.empty() && token[0] == '+' ? 1 : 0);
  double value = 0.0;
  const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), value);
  if (t.empty() || ptr != t.data() + t.size()) return std::nullopt;
  if (ec != std::errc() && ec != std::errc::result_out_of_range) return std::nullopt;
  return parse_real(token);
}

// Finite once stored as float, the precision the mesh keeps.
bool finite_as_float(double v) {
  return std::isfinite(v) && std::abs(v) <= static_cast<double>(std::numeric_limits<float>::max());
}

void report_non_finite(const Census& c, ValidationReport& r) {
  if (c.non_finite == 0) return;
  r.add("non-finite-coordinate", Severity::Fatal, c.non_finite,
        plural(c.non_finite, "vertex has", "vertices have") +
            " a NaN or infinite coordinate (first: " + c.first_non_finite + ")");
}

void note_non_finite(Census& c, const std::string& where) {
  if (c.non_finite++ == 0) c.first_non_finite = where;
}

// OBJ: tokenised the way OpenMesh 9.0's reader does (a line's first token is its keyword; only
// "v" and "f" matter), so that its counts are comparable with the soup.
void census_obj(std::string_view text, Census& c, ValidationReport& r) {
  c.available = true;
  Lines lines(text);
  std::vector<std::int64_t> face;
  while (auto raw = lines.next()) {
    const std::string_view line = trim(*raw);
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string_view> tok = tokens_of(line);
    const std::string where = "line " + std::to_string(lines.number());
    if (tok[0] == "v") {
      ++c.vertices;
      bool finite = true;
      for (std::size_t i = 1; i <= 3; ++i) {
        const std::optional<double> x = i < tok.size() ? parse_real(tok[i]) : std::nullopt;
        if (!x) {
          r.add("malformed", Severity::Fatal, 1, where + ": a vertex needs 3 coordinates");
          return;
        }
        finite = finite && finite_as_float(*x);
      }
      if (!finite) note_non_finite(c, where);
      // "v x y z r g b": the colour OpenMesh's reader passes only for vertices of faces.
      std::optional<double> rgb[3];
      for (std::size_t i = 0; i < 3 && tok.size() == 7; ++i) rgb[i] = parse_real(tok[4 + i]);
      if (rgb[0] && rgb[1] && rgb[2]) {
        c.colours.resize(c.vertices, Eigen::Vector3d::Constant(-1.0));
        c.colours.back() = Eigen::Vector3d(*rgb[0], *rgb[1], *rgb[2]);
        c.coloured++;
        c.colour_type = "float";
      }
    } else if (tok[0] == "f") {
      ++c.faces;
      face.clear();
      for (std::size_t i = 1; i < tok.size(); ++i) {
        const std::string_view index_text = tok[i].substr(0, tok[i].find('/'));
        const std::optional<std::int64_t> index = parse_integer(index_text);
        if (!index) {
          r.add("malformed", Severity::Fatal, 1,
                where + ": '" + std::string(tok[i]) + "' is not a vertex reference");
          return;
        }
        // OpenMesh keeps indices in an int; beyond that its reader loses them silently.
        if (*index > std::numeric_limits<int>::max() || *index < -std::numeric_limits<int>::max()) {
          r.add("index-out-of-range", Severity::Fatal, 1,
                where + ": vertex index " + std::to_string(*index) + " is out of range");
          return;
        }
        // OBJ indices are 1-based; negative ones count back from the latest vertex.
        face.push_back(*index < 0 ? static_cast<std::int64_t>(c.vertices) + *index : *index - 1);
      }
      std::sort(face.begin(), face.end());
      face.erase(std::unique(face.begin(), face.end()), face.end());
      if (face.size() < 3) ++c.reader_dropped_faces;
    }
  }
  if (!c.colours.empty()) c.colours.resize(c.vertices, Eigen::Vector3d::Constant(-1.0));
  report_non_finite(c, r);
}

// ASCII OFF (with the optional ST/C/N prefixes), as OpenMesh's reader reads it: the keyword line
// (whose rest it skips), then numbers that it reads word by word, so the census holds the file
// to the layout under which that reading and this line-by-line one agree. Blank lines are
// skipped by both; '#' lines only here, so they are refused in the data.
void census_off(std::string_view text, Census& c, ValidationReport& r) {
  Lines lines(text);
  const auto header = lines.next_content();
  if (!header) {
    r.add("malformed", Severity::Fatal, 1, "the file is empty (no OFF header)");
    return;
  }
  std::vector<std::string_view> tok = tokens_of(*header);
  const std::string_view keyword = tok[0];
  if (keyword.size() < 3 || keyword.substr(keyword.size() - 3) != "OFF") {
    r.add("malformed", Severity::Fatal, 1, "the file does not start with an OFF header");
    return;
  }
  const std::string_view prefix = keyword.substr(0, keyword.size() - 3);
  // The variants' letters, each at most once and in this order ([ST][C][N][4][n]OFF): anything
  // else (a garbled keyword OpenMesh would still try to read as one) is refused.
  std::size_t at = 0;
  for (char ch : prefix) {
    const std::size_t k = std::string_view("STCN4n").find(ch, at);
    if (k == std::string_view::npos) {
      r.add("malformed", Severity::Fatal, 1,
            "the OFF header keyword is not one of [ST][C][N][4][n]OFF");
      return;
    }
    at = k + 1;
  }
  // The keyword line is the keyword, or the keyword, one blank and BINARY (OpenMesh's test for
  // binary data): OpenMesh skips whatever else is on it, counts included, and reads on from the
  // next line (counts there made it allocate without bound; a BINARY elsewhere on the line sent
  // the file past the census as binary while OpenMesh read it as text: found by fuzz_mesh_off).
  const bool binary = tok.size() == 2 && tok[1] == "BINARY" &&
                      header->size() == keyword.size() + 1 + tok[1].size();
  if (tok.size() > 1 && !binary) {
    r.add("malformed", Severity::Fatal, 1,
          "line " + std::to_string(lines.number()) + ": the OFF keyword line holds more than '" +
              std::string(keyword) + "' (or '" + std::string(keyword) +
              " BINARY'): OpenMesh skips the rest of it and reads the vertex and face counts "
              "from the next line");
    return;
  }
  const bool normals = prefix.find('N') != std::string_view::npos,
             texture = prefix.find("ST") != std::string_view::npos,
             colours = prefix.find('C') != std::string_view::npos;
  // Binary OFF is not read: OpenMesh's binary OFF reader trusts every count and index in the
  // data (no bounds checks), and the census does not walk binary OFF records.
  if (binary) {
    r.add("unsupported", Severity::Fatal, 1,
          "binary OFF ('" + std::string(keyword) +
              " BINARY') is not read: OpenMesh's binary OFF reader does not check its counts and "
              "indices; convert the file to ASCII OFF, PLY or OBJ");
    return;
  }
  // Higher-dimensional variants ("4OFF", "nOFF") are left to OpenMesh alone.
  if (prefix.find('4') != std::string_view::npos ||
      prefix.find('n') != std::string_view::npos)
    return;
  c.available = true;
  // The next line of data, skipping blank lines; nullopt at the end of the file or (reported) at
  // a comment line, which OpenMesh's reader would read as numbers, failing, then go on with
  // stale counts and allocate without bound.
  bool comment = false;
  const auto next_data = [&]() -> std::optional<std::string_view> {
    while (auto raw = lines.next()) {
      const std::string_view t = trim(*raw);
      if (t.empty()) continue;
      if (t[0] != '#') return t;
      comment = true;
      r.add("malformed", Severity::Fatal, 1,
            "line " + std::to_string(lines.number()) +
                ": a comment line inside OFF data (OpenMesh's reader does not skip comments)");
      return std::nullopt;
    }
    return std::nullopt;
  };
  // "nv nf ne", the three counts and nothing else: OpenMesh reads three (with two, it takes the
  // first coordinate for the third; garbage after them it read as records).
  const auto counts = next_data();
  if (comment) return;
  if (counts) tok = tokens_of(*counts);
  const bool counts_only = counts && tok.size() == 3 && parse_integer(tok[2]) &&
                           *parse_integer(tok[2]) >= 0;
  const auto nv = counts_only ? parse_integer(tok[0]) : std::nullopt;
  const auto nf = counts_only ? parse_integer(tok[1]) : std::nullopt;
  if (!nv || !nf || *nv < 0 || *nf < 0) {
    r.add("malformed", Severity::Fatal, 1,
          "the OFF header has no vertex and face counts (a line 'nv nf ne' after the keyword)");
    return;
  }
  c.vertices = static_cast<std::size_t>(*nv);
  c.faces = static_cast<std::size_t>(*nf);
  for (std::size_t v = 0; v < c.vertices; ++v) {
    const auto line = next_data();
    if (comment) return;
    if (!line) {
      r.add("truncated", Severity::Fatal, 1,
            "the file ends after " + plural(v, "vertex", "vertices") + " of the " +
                std::to_string(c.vertices) + " its header declares");
      return;
    }
    // The coordinates, the variant's normal (N) and texture coordinates (ST), then any colour,
    // every one a number that is its whole word. OpenMesh's reader allocates without bound on a
    // line it cannot parse as such (found by fuzz_mesh_off).
    const std::vector<std::string_view> vt = tokens_of(*line);
    const std::size_t expected = 3 + (normals ? 3 : 0) + (texture ? 2 : 0);
    bool numbers = vt.size() >= expected, finite = true;
    for (std::size_t i = 0; numbers && i < vt.size(); ++i) {
      const std::optional<double> x = parse_whole_real(vt[i]);
      numbers = x.has_value();
      if (numbers && i < 3) finite = finite && finite_as_float(*x);
    }
    if (!numbers) {
      r.add("malformed", Severity::Fatal, 1,
            "line " + std::to_string(lines.number()) + ": a vertex of " + std::string(keyword) +
                " is " + std::to_string(expected) + " numbers (then an optional colour)");
      return;
    }
    if (!finite) note_non_finite(c, "vertex " + std::to_string(v));
  }
  for (std::size_t f = 0; f < c.faces; ++f) {
    const auto line = next_data();
    if (comment) return;
    if (!line) {
      r.add("truncated", Severity::Fatal, 1,
            "the file ends after " + plural(f, "face", "faces") + " of the " +
                std::to_string(c.faces) + " its header declares");
      return;
    }
    const std::vector<std::string_view> ft = tokens_of(*line);
    const auto n = parse_integer(ft[0]);
    bool ok = n && *n >= 0 && ft.size() >= static_cast<std::size_t>(*n) + 1;
    for (std::size_t i = 1; ok && i <= static_cast<std::size_t>(*n); ++i) {
      const auto index = parse_integer(ft[i]);
      ok = index && *index <= std::numeric_limits<int>::max() &&
           *index >= std::numeric_limits<int>::min();
    }
    if (!ok) {
      Lines rest = lines;
      const bool last = !rest.next_content().has_value();
      r.add(last ? "truncated" : "malformed", Severity::Fatal, 1,
            "line " + std::to_string(lines.number()) + ": face " + std::to_string(f) +
                (last ? " is cut short" : " is not a vertex count followed by that many indices"));
      return;
    }
    const std::size_t extra = ft.size() - static_cast<std::size_t>(*n) - 1;
    // Without a colour variant (C), OpenMesh reads what follows a face's indices as the next
    // face ("-0+577350259": a face of 577350259 vertices; found by fuzz_mesh_off).
    if (!colours && extra > 0) {
      r.add("malformed", Severity::Fatal, 1,
            "line " + std::to_string(lines.number()) + ": face " + std::to_string(f) +
                " has something after its indices, which OpenMesh reads as the next face (a face "
                "colour needs a C variant, such as COFF)");
      return;
    }
    // After the indices, an optional colour: 1, 3 or 4 non-negative numbers. OpenMesh's reader
    // allocated without bound on a negative one (found by fuzz_mesh_off).
    bool colour = extra == 0 || extra == 1 || extra == 3 || extra == 4;
    for (std::size_t i = ft.size() - extra; colour && i < ft.size(); ++i) {
      const std::optional<double> x = parse_whole_real(ft[i]);
      colour = x && *x >= 0;
    }
    if (!colour) {
      r.add("malformed", Severity::Fatal, 1,
            "line " + std::to_string(lines.number()) + ": face " + std::to_string(f) +
                " has indices followed by something other than a colour (1, 3 or 4 "
                "non-negative values)");
      return;
    }
  }
  report_non_finite(c, r);
}

// PLY, ASCII and binary: the header, then a walk over every record so that truncation and
// non-finite coordinates are seen.
enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

std::optional<PlyType> ply_type(std::string_view name) {
  if (name == "char" || name == "int8") return PlyType::Int8;
  if (name == "uchar" || name == "uint8") return PlyType::UInt8;
  if (name == "short" || name == "int16") return PlyType::Int16;
  if (name == "ushort" || name == "uint16") return PlyType::UInt16;
  if (name == "int" || name == "int32") return PlyType::Int32;
  if (name == "uint" || name == "uint32") return PlyType::UInt32;
  if (name == "float" || name == "float32") return PlyType::Float32;
  if (name == "double" || name == "float64") return PlyType::Float64;
  return std::nullopt;
}

const char* ply_type_name(PlyType t) {
  switch (t) {
    case PlyType::Int8: return "char";
    case PlyType::UInt8: return "uchar";
    case PlyType::Int16: return "short";
    case PlyType::UInt16: return "ushort";
    case PlyType::Int32: return "int";
    case PlyType::UInt32: return "uint";
    case PlyType::Float32: return "float";
    case PlyType::Float64: return "double";
  }
  return "";
}

std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::Int8:
    case PlyType::UInt8: return 1;
    case PlyType::Int16:
    case PlyType::UInt16: return 2;
    case PlyType::Int32:
    case PlyType::UInt32:
    case PlyType::Float32: return 4;
    case PlyType::Float64: return 8;
  }
  return 0;
}

bool ply_integral(PlyType t) { return t != PlyType::Float32 && t != PlyType::Float64; }

// The range of an integer type.
std::pair<double, double> ply_range(PlyType t) {
  switch (t) {
    case PlyType::Int8: return {-128.0, 127.0};
    case PlyType::UInt8: return {0.0, 255.0};
    case PlyType::Int16: return {-32768.0, 32767.0};
    case PlyType::UInt16: return {0.0, 65535.0};
    case PlyType::Int32: return {-2147483648.0, 2147483647.0};
    case PlyType::UInt32: return {0.0, 4294967295.0};
    case PlyType::Float32:
    case PlyType::Float64: break;
  }
  return {-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
}

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::UInt8, type = PlyType::Float32;
};

struct PlyElement {
  std::string name;
  std::size_t count = 0;
  std::vector<PlyProperty> properties;
};

// Reads PLY values one at a time from the body, in the file's encoding.
class PlyBody {
 public:
  enum class Encoding { Ascii, Little, Big };
  PlyBody(std::string_view body, Encoding e) : body_(body), encoding_(e) {}

  // nullopt at the end of the data (truncation) or, in ASCII, for a word that is not wholly a
  // number of type t (an integer type's: a whole number in its range), which would leave
  // OpenMesh's stream-based reader out of step or failed.
  std::optional<double> read(PlyType t) {
    if (encoding_ == Encoding::Ascii) {
      while (pos_ < body_.size() && is_space(body_[pos_])) ++pos_;
      const std::size_t start = pos_;
      while (pos_ < body_.size() && !is_space(body_[pos_])) ++pos_;
      if (pos_ == start) {
        at_end_ = true;
        return std::nullopt;
      }
      const std::string_view word = body_.substr(start, pos_ - start);
      if (!ply_integral(t)) return parse_whole_real(word);
      const std::optional<std::int64_t> value = parse_integer(word);
      const auto [low, high] = ply_range(t);
      if (!value || static_cast<double>(*value) < low || static_cast<double>(*value) > high)
        return std::nullopt;
      return static_cast<double>(*value);
    }
    const std::size_t n = ply_size(t);
    if (pos_ + n > body_.size()) {
      at_end_ = true;
      return std::nullopt;
    }
    unsigned char bytes[8];
    std::memcpy(bytes, body_.data() + pos_, n);
    pos_ += n;
    const bool swap = (encoding_ == Encoding::Big) != (std::endian::native == std::endian::big);
    if (swap) std::reverse(bytes, bytes + n);
    switch (t) {
      case PlyType::Int8: return static_cast<double>(static_cast<std::int8_t>(bytes[0]));
      case PlyType::UInt8: return static_cast<double>(bytes[0]);
      case PlyType::Int16: return static_cast<double>(load<std::int16_t>(bytes));
      case PlyType::UInt16: return static_cast<double>(load<std::uint16_t>(bytes));
      case PlyType::Int32: return static_cast<double>(load<std::int32_t>(bytes));
      case PlyType::UInt32: return static_cast<double>(load<std::uint32_t>(bytes));
      case PlyType::Float32: return static_cast<double>(load<float>(bytes));
      case PlyType::Float64: return load<double>(bytes);
    }
    return std::nullopt;
  }
  bool at_end() const { return at_end_; }

 private:
  template <class T>
  static T load(const unsigned char* bytes) {
    T value;
    std::memcpy(&value, bytes, sizeof(T));
    return value;
  }
  std::string_view body_;
  Encoding encoding_;
  std::size_t pos_ = 0;
  bool at_end_ = false;
};

void census_ply(std::string_view text, Census& c, ValidationReport& r) {
  Lines lines(text);
  const auto magic = lines.next();
  if (!magic || trim(*magic) != "ply") {
    r.add("malformed", Severity::Fatal, 1, "the file does not start with 'ply'");
    return;
  }
  std::optional<PlyBody::Encoding> encoding;
  std::vector<PlyElement> elements;
  bool header_done = false;
  std::size_t body_offset = 0;
  // Where the line after the latest comment starts (kNoComment: the last line was no comment).
  constexpr std::size_t kNoComment = static_cast<std::size_t>(-1);
  std::size_t after_comment = kNoComment;
  while (auto raw = lines.next()) {
    const std::vector<std::string_view> tok = tokens_of(*raw);
    if (tok.empty()) continue;
    const std::string where = "header line " + std::to_string(lines.number());
    if (tok.size() == 1 && tok[0] == "end_header") {
      header_done = true;
      body_offset = static_cast<std::size_t>(raw->data() + raw->size() - text.data()) + 1;
      // OpenMesh takes binary data to start 12 bytes (14 where a CRLF comes first) past the end
      // of the word before end_header, or of the latest comment line: "\nend_header\n" or
      // "\r\nend_header\r\n". Any other gap has it read the data out of step (list lengths from
      // the wrong bytes), so must not be there.
      std::size_t from = static_cast<std::size_t>(raw->data() - text.data());
      while (from > 0 && is_space(text[from - 1])) --from;
      if (after_comment != kNoComment) from = std::min(after_comment, body_offset);
      const std::string_view gap = text.substr(from, body_offset - from);
      if (encoding && *encoding != PlyBody::Encoding::Ascii &&
          gap.size() != (gap.substr(0, 2) == "\r\n" ? 14u : 12u)) {
        r.add("malformed", Severity::Fatal, 1,
              where + ": in binary PLY, end_header is the line right after the last header "
                      "statement, which ends in its last word, with the same line ending "
                      "(OpenMesh counts the bytes to the data from that word)");
        return;
      }
      break;
    }
    after_comment = kNoComment;
    if (tok[0] == "comment")
      after_comment = static_cast<std::size_t>(raw->data() + raw->size() - text.data()) + 1;
    if (tok[0] == "format") {
      // "format <encoding> 1.0" exactly: OpenMesh's header parser hung on a garbled version
      // (found by fuzz_mesh_ply).
      if (tok.size() != 3 || tok[2] != "1.0") {
        r.add("malformed", Severity::Fatal, 1,
              where + ": the format line is not 'format <encoding> 1.0'");
        return;
      }
      if (tok[1] == "ascii")
        encoding = PlyBody::Encoding::Ascii;
      else if (tok[1] == "binary_little_endian")
        encoding = PlyBody::Encoding::Little;
      else if (tok[1] == "binary_big_endian")
        encoding = PlyBody::Encoding::Big;
    } else if (tok[0] == "element" && tok.size() != 3) {
      // OpenMesh reads the header as one stream of words, not lines: a word too many or too few
      // puts it out of step, so that it takes end_header for a value and then loops at the end
      // of the file (found by fuzz_mesh_ply). Every header line is its statement exactly.
      r.add("malformed", Severity::Fatal, 1,
            where + ": an element needs a name and a count, and nothing more");
      return;
    } else if (tok[0] == "end_header" && tok.size() != 1) {
      r.add("malformed", Severity::Fatal, 1, where + ": end_header is a line of its own");
      return;
    } else if (tok[0] == "property" && elements.empty()) {
      // OpenMesh's reader crashes on it (a property of no element).
      r.add("malformed", Severity::Fatal, 1, where + ": a property before any element");
      return;
    } else if (tok[0] == "element") {
      // OpenMesh reads the count into a 32-bit unsigned integer, looping forever on more.
      const auto count = parse_integer(tok[2]);
      if (!count || *count < 0 || *count > std::numeric_limits<std::uint32_t>::max()) {
        r.add("malformed", Severity::Fatal, 1,
              where + ": bad element count (a whole number from 0 to 4294967295)");
        return;
      }
      elements.push_back({std::string(tok[1]), static_cast<std::size_t>(*count), {}});
    } else if (tok[0] == "property" && !elements.empty()) {
      PlyProperty p;
      std::optional<PlyType> type, count_type;
      if (tok.size() != (tok.size() > 1 && tok[1] == "list" ? 5u : 3u)) {
        r.add("malformed", Severity::Fatal, 1,
              where + ": a property line is 'property <type> <name>' or 'property list "
                      "<count type> <type> <name>', nothing more");
        return;
      }
      if (tok[1] == "list") {
        p.is_list = true;
        count_type = ply_type(tok[2]);
        type = ply_type(tok[3]);
        p.name = std::string(tok[4]);
      } else {
        count_type = PlyType::UInt8;
        type = ply_type(tok[1]);
        p.name = std::string(tok[2]);
      }
      if (!type || !count_type) {
        r.add("malformed", Severity::Fatal, 1, where + ": unknown property type");
        return;
      }
      // A list's length is a count: an integer type (a float one, whose values reach past any
      // count, was found by fuzz_mesh_ply).
      if (!ply_integral(*count_type)) {
        r.add("malformed", Severity::Fatal, 1,
              where + ": the count type of list '" + p.name + "' is not an integer type");
        return;
      }
      p.type = *type;
      p.count_type = *count_type;
      elements.back().properties.push_back(p);
    } else if (tok[0] == "obj_info" &&
               std::any_of(tok.begin() + 1, tok.end(), [](std::string_view w) {
                 return w == "element" || w == "property" || w == "end_header" ||
                        w == "format" || w == "comment";
               })) {
      // OpenMesh reads an obj_info line's words as keywords (a comment's it skips).
      r.add("malformed", Severity::Fatal, 1,
            where + ": an obj_info line holds a header keyword, which OpenMesh would obey");
      return;
    } else if (tok[0] != "format" && tok[0] != "comment" && tok[0] != "obj_info") {
      // OpenMesh's header parser can loop without end on an unknown line (found by
      // fuzz_mesh_ply): the PLY header has only these keywords.
      r.add("malformed", Severity::Fatal, 1,
            where + ": '" + std::string(tok[0].substr(0, 32)) +
                "' is not a PLY header keyword (format, comment, obj_info, element, property, "
                "end_header)");
      return;
    }
  }
  if (!header_done || !encoding) {
    r.add(header_done ? "malformed" : "truncated", Severity::Fatal, 1,
          header_done ? "the PLY header has no known format line"
                      : "the file ends inside the PLY header");
    return;
  }
  // Triangle strips (element "tristrips", a vertex_indices list with -1 between strips) are not
  // read: say so rather than report a mesh without faces.
  const bool has_faces = std::any_of(elements.begin(), elements.end(),
                                     [](const PlyElement& e) { return e.name == "face"; });
  if (!has_faces && std::any_of(elements.begin(), elements.end(),
                                [](const PlyElement& e) { return e.name == "tristrips"; })) {
    r.add("unsupported", Severity::Fatal, 1,
          "the faces are stored as triangle strips (element 'tristrips'), which are not read: "
          "convert them to an element 'face' (for example with MeshLab or meshio)");
    return;
  }
  if (std::none_of(elements.begin(), elements.end(),
                   [](const PlyElement& e) { return e.name == "vertex"; })) {
    // OpenMesh's reader can hang on a header without one (found by fuzz_mesh_ply).
    r.add("malformed", Severity::Fatal, 1, "the PLY header declares no element 'vertex'");
    return;
  }
  c.available = true;
  PlyBody body(text.substr(std::min(body_offset, text.size())), *encoding);
  for (const PlyElement& e : elements) {
    const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
    // The vertex colour's properties (index into e.properties, or -1).
    int colour_at[3] = {-1, -1, -1};
    if (is_vertex) {
      const char* const names[3] = {"red", "green", "blue"};
      for (std::size_t i = 0; i < e.properties.size(); ++i)
        for (int k = 0; k < 3; ++k)
          if (!e.properties[i].is_list && e.properties[i].name == names[k])
            colour_at[k] = static_cast<int>(i);
      if (colour_at[0] >= 0 && colour_at[1] >= 0 && colour_at[2] >= 0) {
        const PlyType t = e.properties[static_cast<std::size_t>(colour_at[0])].type;
        bool same = true;
        for (int k = 1; k < 3; ++k)
          same = same && e.properties[static_cast<std::size_t>(colour_at[k])].type == t;
        c.colour_type = same ? ply_type_name(t) : "mixed";
        c.coloured = e.count;  // one per record walked below (a corrupt count allocates nothing)
      } else {
        colour_at[0] = colour_at[1] = colour_at[2] = -1;
      }
    }
    if (is_vertex) c.vertices = e.count;
    if (is_face) c.faces = e.count;
    // Records of no properties hold no bytes: nothing to walk (a count of billions of them was
    // a loop of billions here: found by fuzz_mesh_ply). OpenMesh makes a vertex or a face of
    // each, though, which such a count would exhaust memory for.
    if (e.properties.empty() && e.count > 0 && (is_vertex || is_face)) {
      r.add("malformed", Severity::Fatal, 1,
            "element '" + e.name + "' declares " + std::to_string(e.count) +
                " records but no properties");
      return;
    }
    if (e.properties.empty()) continue;
    for (std::size_t k = 0; k < e.count; ++k) {
      bool finite = true;
      if (colour_at[0] >= 0) c.colours.emplace_back(Eigen::Vector3d::Constant(-1.0));
      for (const PlyProperty& p : e.properties) {
        // A list is its length, then that many values; a scalar is one value.
        std::optional<double> length = p.is_list ? body.read(p.count_type) : 1.0;
        bool ok = length && *length >= 0 && *length == std::floor(*length);
        for (std::size_t i = 0; ok && i < static_cast<std::size_t>(*length); ++i) {
          const std::optional<double> value = body.read(p.type);
          ok = value.has_value();
          if (ok && is_vertex && (p.name == "x" || p.name == "y" || p.name == "z"))
            finite = finite && finite_as_float(*value);
          const int at = static_cast<int>(&p - e.properties.data());
          for (int ch = 0; ok && ch < 3; ++ch)
            if (colour_at[ch] == at) c.colours.back()[ch] = *value;
        }
        if (!ok) {
          const std::string record = "element '" + e.name + "' record " + std::to_string(k) +
                                     " of " + std::to_string(e.count);
          if (body.at_end())
            r.add("truncated", Severity::Fatal, 1, "the file ends in " + record);
          else
            r.add("malformed", Severity::Fatal, 1,
                  "unreadable value in " + record + " (not a number of the property's type)");
          return;
        }
      }
      if (is_vertex && !finite) note_non_finite(c, "vertex " + std::to_string(k));
    }
  }
  report_non_finite(c, r);
}

// STL: binary when the size matches the header's triangle count (OpenMesh's own rule), ASCII
// when the text starts with "solid"; anything else is a truncated or foreign binary file.
constexpr std::size_t kStlHeaderBytes = 84;    // 80-byte comment + uint32 triangle count
constexpr std::size_t kStlTriangleBytes = 50;  // normal + 3 corners (12 floats) + uint16 attribute

[[maybe_unused]] std::uint32_t byte_swapped(std::uint32_t x) {
  return (x >> 24) | ((x >> 8) & 0xff00u) | ((x << 8) & 0xff0000u) | (x << 24);
}

bool same_corner(const float* a, const float* b) {
  return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

void census_stl_binary(std::string_view data, std::size_t n_triangles, Census& c) {
  c.available = true;
  c.vertex_count_known = false;
  c.faces = n_triangles;
  for (std::size_t t = 0; t < n_triangles; ++t) {
    float v[12];
    std::memcpy(v, data.data() + kStlHeaderBytes + t * kStlTriangleBytes, sizeof v);
    if constexpr (std::endian::native == std::endian::big)
      for (float& x : v) x = std::bit_cast<float>(byte_swapped(std::bit_cast<std::uint32_t>(x)));
    bool finite = true;
    for (int i = 3; i < 12; ++i) finite = finite && std::isfinite(v[i]);
    if (!finite)
      note_non_finite(c, "triangle " + std::to_string(t));
    else if (same_corner(v + 3, v + 6) || same_corner(v + 3, v + 9) || same_corner(v + 6, v + 9))
      ++c.reader_dropped_faces;
  }
}

void census_stl_ascii(std::string_view text, Census& c, ValidationReport& r) {
  c.available = true;
  c.vertex_count_known = false;
  Lines lines(text);
  std::string_view last;
  while (auto raw = lines.next()) {
    const std::string_view line = trim(*raw);
    if (line.empty()) continue;
    last = line;
    // OpenMesh takes any line containing "outer" as the start of a triangle's 3 corners.
    if (lower(std::string(line)).find("outer") == std::string::npos) continue;
    ++c.faces;
    float corner[3][3];
    bool finite = true;
    for (int i = 0; i < 3; ++i) {
      const auto vertex_line = lines.next();
      if (!vertex_line) {
        r.add("truncated", Severity::Fatal, 1,
              "the file ends inside triangle " + std::to_string(c.faces - 1));
        return;
      }
      const std::vector<std::string_view> tok = tokens_of(*vertex_line);
      for (std::size_t k = 0; k < 3; ++k) {
        const auto x = tok.size() == 4 && lower(std::string(tok[0])) == "vertex"
                           ? parse_real(tok[k + 1])
                           : std::nullopt;
        if (!x) {
          Lines rest = lines;  // a bad last line is where the file was cut
          const bool cut = !rest.next_content().has_value();
          r.add(cut ? "truncated" : "malformed", Severity::Fatal, 1,
                cut ? "the file ends inside triangle " + std::to_string(c.faces - 1)
                    : "line " + std::to_string(lines.number()) + ": expected 'vertex x y z'");
          return;
        }
        finite = finite && finite_as_float(*x);
        corner[i][k] = static_cast<float>(*x);
      }
      last = trim(*vertex_line);
    }
    if (!finite)
      note_non_finite(c, "triangle " + std::to_string(c.faces - 1));
    else if (same_corner(corner[0], corner[1]) || same_corner(corner[0], corner[2]) ||
             same_corner(corner[1], corner[2]))
      ++c.reader_dropped_faces;
  }
  if (lower(std::string(last)).rfind("endsolid", 0) != 0) {
    r.add("truncated", Severity::Fatal, 1, "the file ends before 'endsolid'");
    return;
  }
  report_non_finite(c, r);
}

void census_stl(std::string_view data, Census& c, ValidationReport& r) {
  std::size_t declared = 0;
  if (data.size() >= kStlHeaderBytes) {
    std::uint32_t n = 0;
    std::memcpy(&n, data.data() + 80, sizeof n);
    if constexpr (std::endian::native == std::endian::big) n = byte_swapped(n);
    declared = n;
    if (data.size() == kStlHeaderBytes + kStlTriangleBytes * declared) {
      census_stl_binary(data, declared, c);
      report_non_finite(c, r);
      return;
    }
  }
  const bool looks_ascii = lower(std::string(trim(data.substr(0, 256)).substr(0, 5))) == "solid" &&
                           std::find(data.begin(), data.end(), '\0') == data.end();
  if (looks_ascii) {
    census_stl_ascii(data, c, r);
    return;
  }
  if (data.size() < kStlHeaderBytes) {
    r.add("truncated", Severity::Fatal, 1,
          "binary STL shorter than its " + std::to_string(kStlHeaderBytes) + "-byte header");
  } else if (data.size() < kStlHeaderBytes + kStlTriangleBytes * declared) {
    r.add("truncated", Severity::Fatal, 1,
          "binary STL header declares " + std::to_string(declared) + " triangles (" +
              std::to_string(kStlHeaderBytes + kStlTriangleBytes * declared) +
              " bytes) but the file has " + std::to_string(data.size()) + " bytes");
  } else {
    r.add("malformed", Severity::Fatal, 1,
          "neither ASCII STL nor binary STL of the size its header declares");
  }
}

}  // namespace

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

std::string plural(std::size_t n, const char* one, const char* many) {
  return std::to_string(n) + " " + (n == 1 ? one : many);
}

Census take_census(std::string_view data, const std::string& ext, ValidationReport& r) {
  Census census;
  if (ext == "obj")
    census_obj(data, census, r);
  else if (ext == "off")
    census_off(data, census, r);
  else if (ext == "ply")
    census_ply(data, census, r);
  else if (ext == "stl")
    census_stl(data, census, r);
  return census;
}

}  // namespace prt
