// NRRD: attached (.nrrd) and detached (.nhdr) headers (importers.h). Reference: the NRRD file
// format specification, teem.sourceforge.net/nrrd/format.html (NRRD0001..NRRD0005).
// Orientation: "space directions" (the world step of each axis) and "space origin" (the world
// position of the first voxel's centre) become the index-to-world transform; the anatomical
// spaces are converted to LPS, others kept as named. Without "space directions", "spacings"
// gives the spacing and there is no orientation.
#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <string_view>

#include "volume/importers/importers.h"
#include "volume/importers/text_fields.h"
#include "volume/importers/voxel_stream.h"

namespace vmdsm::volume {

namespace {

constexpr uint64_t kMaxHeader = uint64_t(4) << 20;

Result<SampleType> nrrdType(const std::string& path, std::string_view v) {
    const std::string t = text::lower(text::trim(v));
    static const std::map<std::string, SampleType> kTypes = {
        {"signed char", SampleType::kInt8},       {"int8", SampleType::kInt8},
        {"int8_t", SampleType::kInt8},            {"uchar", SampleType::kUint8},
        {"unsigned char", SampleType::kUint8},    {"uint8", SampleType::kUint8},
        {"uint8_t", SampleType::kUint8},          {"short", SampleType::kInt16},
        {"short int", SampleType::kInt16},        {"signed short", SampleType::kInt16},
        {"signed short int", SampleType::kInt16}, {"int16", SampleType::kInt16},
        {"int16_t", SampleType::kInt16},          {"ushort", SampleType::kUint16},
        {"unsigned short", SampleType::kUint16},  {"unsigned short int", SampleType::kUint16},
        {"uint16", SampleType::kUint16},          {"uint16_t", SampleType::kUint16},
        {"int", SampleType::kInt32},              {"signed int", SampleType::kInt32},
        {"int32", SampleType::kInt32},            {"int32_t", SampleType::kInt32},
        {"uint", SampleType::kUint32},            {"unsigned int", SampleType::kUint32},
        {"uint32", SampleType::kUint32},          {"uint32_t", SampleType::kUint32},
        {"float", SampleType::kFloat32},          {"double", SampleType::kFloat64},
    };
    auto it = kTypes.find(t);
    if (it != kTypes.end()) return it->second;
    if (t.find("long") != std::string::npos || t.find("64") != std::string::npos)
        return fail(path, ": NRRD type '", t, "' (64-bit integers) is not supported");
    if (t == "block") return fail(path, ": NRRD type 'block' is not supported");
    return fail(path, ": unknown NRRD type '", t, "'");
}

// Offset just after `lines` newlines, counted from byte `pos` of `file`.
Result<uint64_t> skipLines(const std::string& file, uint64_t pos, uint64_t lines) {
    while (lines > 0) {
        auto chunk = text::readFilePrefix(file, pos + (uint64_t(1) << 20));
        if (!chunk) return chunk.error();
        if (chunk->size() <= pos)
            return fail(file, ": truncated: the file ends before the ", lines,
                        " lines that 'line skip' says to skip");
        for (uint64_t i = pos; i < chunk->size() && lines > 0; ++i, ++pos)
            if ((*chunk)[i] == '\n') --lines;
    }
    return pos;
}

// "(a,b,c)" at the front of `v` (after blanks): the vector, and `v` moved past it. `field` names
// the header field in errors.
Result<std::array<double, 3>> nrrdVector(const std::string& path, const char* field,
                                         std::string_view& v) {
    v = text::trim(v);
    const size_t close = v.find(')');
    if (v.empty() || v.front() != '(' || close == std::string_view::npos)
        return fail(path, ": NRRD field '", field, "' is malformed (expected (x,y,z) vectors)");
    std::string inner(v.substr(1, close - 1));
    for (char& c : inner)
        if (c == ',') c = ' ';
    const auto parts = text::splitWhitespace(inner);
    if (parts.size() != 3)
        return fail(path, ": NRRD field '", field, "': a vector has ", parts.size(),
                    " components, the 3-D space needs 3");
    std::array<double, 3> out{};
    for (size_t i = 0; i < 3; ++i) {
        auto d = text::parseDouble(parts[i]);
        if (!d) return fail(path, ": NRRD field '", field, "': ", d.message());
        out[i] = *d;
    }
    v = v.substr(close + 1);
    return out;
}

// The index-to-world transform from "space directions" and "space origin", in LPS for the
// anatomical spaces (RAS: x and y negated; LAS: y negated), else in the space as named. Sets
// nothing without "space directions".
// `timeAxis`: a 4-D file, whose fourth direction is "none".
template <typename Get>
Status nrrdOrientation(const std::string& path, const Get& get, bool timeAxis, ImportSource& s) {
    const std::string* sd = get({"space directions"});
    const std::string* so = get({"space origin"});
    if (!sd) {
        if (so) s.notes.push_back("NRRD 'space origin' without 'space directions': not applied");
        return {};
    }
    std::array<double, 3> flip{1, 1, 1};
    std::string space = "unspecified";
    if (const std::string* sp = get({"space"})) {
        const std::string n = text::lower(text::trim(*sp));
        if (n == "left-posterior-superior" || n == "lps") {
            space = "LPS";
        } else if (n == "right-anterior-superior" || n == "ras") {
            space = "LPS";
            flip = {-1, -1, 1};
        } else if (n == "left-anterior-superior" || n == "las") {
            space = "LPS";
            flip = {1, -1, 1};
        } else if (n == "scanner-xyz" || n == "3d-right-handed" || n == "3d-left-handed") {
            space = n;
        } else if (n.find("-time") != std::string::npos || n == "rast" || n == "last" ||
                   n == "lpst" || n == "scanner-xyz-time" || n == "3d-right-handed-time" ||
                   n == "3d-left-handed-time") {
            return fail(path, ": NRRD space '", *sp, "' has a time axis; only 3-D spaces are "
                              "supported");
        } else {
            return fail(path, ": NRRD field 'space' = '", *sp, "' is not a space NRRD defines");
        }
    } else if (const std::string* sdim = get({"space dimension"})) {
        auto d = text::parseUint(*sdim);
        if (!d || *d != 3)
            return fail(path, ": NRRD field 'space dimension' = '", *sdim, "' (only 3)");
    } else {
        s.notes.push_back("NRRD 'space directions' without 'space' or 'space dimension': the "
                          "world space is unspecified");
    }
    std::array<std::array<double, 3>, 3> cols{};
    std::string_view v = *sd;
    for (int a = 0; a < 3; ++a) {
        if (text::startsWith(text::trim(v), "none"))
            return fail(path, ": NRRD 'space directions' axis ", a,
                        " is 'none' (not a spatial axis)");
        auto c = nrrdVector(path, "space directions", v);
        if (!c) return c.error();
        cols[size_t(a)] = *c;
    }
    v = text::trim(v);
    if (timeAxis && text::startsWith(v, "none")) v = text::trim(v.substr(4));  // the time axis
    if (!v.empty())
        return fail(path, ": NRRD field 'space directions' has more than ",
                    timeAxis ? "3 vectors and 'none'" : "3 vectors");
    std::array<double, 3> origin{0, 0, 0};
    if (so) {
        std::string_view o = *so;
        auto c = nrrdVector(path, "space origin", o);
        if (!c) return c.error();
        origin = *c;
    } else {
        s.notes.push_back("NRRD: no 'space origin': voxel (0, 0, 0) at the world origin");
    }
    for (int r = 0; r < 3; ++r) {
        for (auto& c : cols) c[size_t(r)] = 0.0 + flip[size_t(r)] * c[size_t(r)];  // no −0
        origin[size_t(r)] = 0.0 + flip[size_t(r)] * origin[size_t(r)];
    }
    const WorldTransform t = WorldTransform::fromColumns(cols, origin, space);
    VMDSM_TRY(t.check(path + ": NRRD 'space directions'/'space origin'"));
    if (get({"spacings"}))
        s.notes.push_back("NRRD 'spacings' ignored: 'space directions' given (their lengths are "
                          "the spacing)");
    s.indexToWorld = t;
    s.spacing = t.spacing();
    s.notes.push_back("orientation from the NRRD 'space directions' and 'space origin'" +
                      (space == "LPS" ? std::string(" (as LPS)") : " (space " + space + ")"));
    return {};
}

}  // namespace

Result<ImportSource> importNrrd(const std::string& path) {
    auto head = text::readFilePrefix(path, kMaxHeader);
    if (!head) return head.error();
    const std::string& h = *head;
    auto first = text::lineAt(h, 0);
    if (!first || !text::startsWith(first->text, "NRRD000") || first->text.size() != 8 ||
        first->text[7] < '1' || first->text[7] > '5')
        return fail(path, ": not a NRRD file (bad magic: the first line should be NRRD0001 .. "
                          "NRRD0005)");

    std::map<std::string, std::string> f;  // field -> description
    uint64_t pos = first->next;
    bool ended = false;
    uint64_t dataStart = 0;
    while (auto line = text::lineAt(h, pos)) {
        pos = line->next;
        if (line->text.empty()) {  // blank line: end of header, data follows (attached)
            ended = true;
            dataStart = line->next;
            break;
        }
        if (line->text.front() == '#') continue;
        const size_t kv = line->text.find(":=");
        size_t colon = line->text.find(": ");
        if (colon == std::string_view::npos && line->text.back() == ':')
            colon = line->text.size() - 1;  // a field with an empty description
        if (kv != std::string_view::npos && (colon == std::string_view::npos || kv < colon))
            continue;  // key/value pair: not ours
        if (colon == std::string_view::npos)
            return fail(path, ": malformed NRRD header line '", line->text, "'");
        std::string key = text::lower(text::trim(line->text.substr(0, colon)));
        if (f.count(key)) return fail(path, ": NRRD field '", key, "' appears twice");
        f[key] = std::string(text::trim(line->text.substr(std::min(colon + 2, line->text.size()))));
        if (!line->terminated) break;
    }
    auto get = [&](std::initializer_list<const char*> names) -> const std::string* {
        for (const char* n : names) {
            auto it = f.find(n);
            if (it != f.end()) return &it->second;
        }
        return nullptr;
    };

    ImportSource s;
    s.format = "nrrd";
    s.headerPath = path;
    for (const char* req : {"dimension", "type", "sizes", "encoding"})
        if (!f.count(req)) return fail(path, ": NRRD field '", req, "' is missing");
    auto dim = text::parseUint(f["dimension"]);
    if (!dim) return fail(path, ": NRRD field 'dimension': ", dim.message());
    if (*dim != 3 && *dim != 4)
        return fail(path, ": NRRD dimension ", *dim,
                    " is not supported (3-D scalar volumes, and 4-D with time as the last axis)");
    auto type = nrrdType(path, f["type"]);
    if (!type) return type.error();
    s.sampleType = *type;
    auto sizes = text::splitWhitespace(f["sizes"]);
    if (sizes.size() != *dim)
        return fail(path, ": NRRD field 'sizes' has ", sizes.size(), " values, expected ", *dim);
    for (size_t a = 0; a < sizes.size(); ++a) {
        auto v = text::parseUint(sizes[a]);
        if (!v) return fail(path, ": NRRD field 'sizes': ", v.message());
        if (a < 3) s.dims[a] = *v;
        else s.timesteps = *v;  // 4-D: the slowest axis is time (vmdsm brick makes a series)
    }
    if (*dim == 4) {
        if (s.timesteps == 0) return fail(path, ": NRRD field 'sizes': the time axis is 0");
        // The first three axes must be the spatial ones: a vector or list axis there (kinds
        // "vector domain domain domain", a field's usual layout) would be misread as space.
        if (const std::string* k = get({"kinds"})) {
            auto kinds = text::splitWhitespace(*k);
            for (size_t a = 0; a < 3 && a < kinds.size(); ++a) {
                const std::string kind = text::lower(kinds[a]);
                if (kind != "domain" && kind != "space")
                    return fail(path, ": NRRD 4-D axis ", a, " is of kind '", kinds[a],
                                "'; only the last axis may be time (axes 0..2 domain or space)");
            }
        }
    }

    const std::string enc = text::lower(f["encoding"]);
    if (enc == "raw") {
        s.encoding = Encoding::kBinary;
    } else if (enc == "gzip" || enc == "gz") {
        s.encoding = Encoding::kBinary;
        s.compression = Compression::kGzip;
    } else if (enc == "txt" || enc == "text" || enc == "ascii") {
        s.encoding = Encoding::kAscii;
    } else if (enc == "hex" || enc == "bzip2" || enc == "bz2" || enc == "zrl") {
        return fail(path, ": unsupported encoding '", enc,
                    "' (NRRD encodings supported: raw, gzip, ascii)");
    } else {
        return fail(path, ": unsupported encoding '", enc,
                    "' (unknown to NRRD; supported: raw, gzip, ascii)");
    }

    if (const std::string* e = get({"endian"})) {
        const std::string v = text::lower(*e);
        if (v == "little") s.byteOrder = ByteOrder::kLittle;
        else if (v == "big") s.byteOrder = ByteOrder::kBig;
        else return fail(path, ": NRRD field 'endian' is '", *e, "' (expected little or big)");
    } else if (sampleSize(s.sampleType) > 1 && s.encoding == Encoding::kBinary) {
        return fail(path, ": NRRD field 'endian' is missing (needed for ",
                    sampleTypeName(s.sampleType), " data)");
    }

    if (const std::string* sp = get({"spacings"}); sp && !get({"space directions"})) {
        auto v = text::splitWhitespace(*sp);
        if (v.size() != *dim) return fail(path, ": NRRD field 'spacings' needs ", *dim, " values");
        for (int a = 0; a < 3; ++a) {
            auto d = text::parseDouble(v[a], true);
            if (!d) return fail(path, ": NRRD field 'spacings': ", d.message());
            if (std::isnan(*d)) {
                s.notes.push_back("NRRD spacing " + std::to_string(a) + " is nan: using 1");
                s.spacing[a] = 1;
            } else {
                s.spacing[a] = std::fabs(*d);
            }
        }
    }
    VMDSM_TRY(nrrdOrientation(path, get, *dim == 4, s));

    int64_t byteSkip = 0;
    uint64_t lineSkip = 0;
    if (const std::string* b = get({"byte skip", "byteskip"})) {
        auto v = text::parseInt(*b);
        if (!v || *v < -1) return fail(path, ": NRRD field 'byte skip' is '", *b, "'");
        byteSkip = *v;
    }
    if (const std::string* l = get({"line skip", "lineskip"})) {
        auto v = text::parseUint(*l);
        if (!v) return fail(path, ": NRRD field 'line skip': ", v.message());
        lineSkip = *v;
    }

    uint64_t base = 0;
    if (const std::string* df = get({"data file", "datafile"})) {
        if (text::startsWith(*df, "LIST") || df->find('%') != std::string::npos ||
            text::splitWhitespace(*df).size() != 1)
            return fail(path, ": NRRD 'data file: ", *df,
                        "' names several files; only a single data file is supported");
        s.dataPath = text::resolveBeside(path, *df);
    } else {
        if (!ended) {
            if (h.size() >= kMaxHeader)
                return fail(path, ": NRRD header is longer than ", kMaxHeader, " bytes");
            return fail(path, ": NRRD header has no blank line ending it and no 'data file' "
                              "field (truncated?)");
        }
        s.dataPath = path;
        base = dataStart;
    }
    if (lineSkip > 0) {
        auto p = skipLines(s.dataPath, base, lineSkip);
        if (!p) return p.error();
        base = *p;
    }
    if (byteSkip == -1) {
        if (s.compression != Compression::kNone || s.encoding != Encoding::kBinary)
            return fail(path, ": NRRD 'byte skip: -1' is only allowed with raw encoding");
        struct stat st {};
        if (::stat(s.dataPath.c_str(), &st) != 0)
            return fail(s.dataPath, ": cannot open the data file");
        auto bytes = checkedVolumeBytes(s.dims, sampleSize(s.sampleType));
        if (!bytes) return fail(path, ": ", bytes.message());
        if (uint64_t(st.st_size) < base + *bytes)
            return fail(s.dataPath, ": truncated: ", *bytes, " bytes of data are needed at the "
                        "end of the file (byte skip -1) but it has only ", st.st_size);
        s.fileOffset = uint64_t(st.st_size) - *bytes;
    } else if (s.compression == Compression::kGzip) {
        s.fileOffset = base;
        s.streamSkip = uint64_t(byteSkip);  // applies to the decompressed data
    } else {
        s.fileOffset = base + uint64_t(byteSkip);
    }
    if (s.encoding == Encoding::kAscii) s.notes.push_back("NRRD ascii encoding");
    VMDSM_TRY(validateSource(s));
    return s;
}

}  // namespace vmdsm::volume
