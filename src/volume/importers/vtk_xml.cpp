// VTK XML image data (.vti) through expat (importers.h). Reference: VTK's "VTK File Formats"
// (XML formats) and vtkXMLDataParser. The XML part is parsed once at import for the structure
// and the byte positions of the chosen DataArray; the voxels are then streamed from the file
// without holding the array:
//
//   format="ascii"     numbers between the DataArray tags          → ASCII parser
//   format="binary"    base64 between the tags                     → base64 → VTK block reader
//   format="appended"  at `offset` after the '_' that opens <AppendedData>, raw or base64 bytes
//                                                                   → (base64 →) VTK block reader
//
// The VTK block reader takes the header that VTK puts before every binary array (integers of
// header_type, in byte_order): uncompressed, the array's byte count; with vtkZLibDataCompressor,
// the number of blocks, the block size, the last block's size and each block's compressed size,
// then the blocks, each one zlib stream. Blocks are inflated one at a time (two block buffers).
// Appended raw data after '_' is not well-formed XML, so the parser is stopped at the
// <AppendedData> tag and the '_' found by hand, as VTK does.
#include <expat.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <type_traits>
#include <vector>

#include "volume/importers/importers.h"
#include "volume/importers/text_fields.h"
#include "volume/importers/voxel_stream.h"

namespace vmdsm::volume {

namespace {

constexpr uint64_t kMaxBlock = uint64_t(256) << 20;  // a compressed block's size, at most
constexpr uint64_t kChunk = uint64_t(1) << 20;

struct ArrayInfo {
    std::string name, type, format;
    uint64_t offset = 0;  // appended only
    bool hasOffset = false;
    uint64_t components = 1;
    uint64_t contentBegin = 0, contentEnd = 0;  // inline: bytes between the tags
    bool inPointData = false;
};

struct Parsed {
    std::string type, byteOrder = "LittleEndian", headerType = "UInt32", compressor;
    std::string wholeExtent, spacing, origin, direction, pieceExtent, scalars;
    bool sawImageData = false;
    int pieces = 0;
    std::vector<ArrayInfo> arrays;  // PointData arrays, in file order
    uint64_t cellArrays = 0;
    bool appended = false;
    std::string appendedEncoding;
    uint64_t appendedTagEnd = 0;  // just after the <AppendedData ...> tag
    // Parser state.
    std::vector<std::string> stack;
    std::optional<ArrayInfo> open;
    XML_Parser parser = nullptr;
    std::string error;
};

const char* attr(const char** atts, const char* name) {
    for (int i = 0; atts[i]; i += 2)
        if (std::strcmp(atts[i], name) == 0) return atts[i + 1];
    return nullptr;
}

void XMLCALL onStart(void* user, const XML_Char* name, const XML_Char** atts) {
    auto& p = *static_cast<Parsed*>(user);
    const std::string n = name;
    const std::string parent = p.stack.empty() ? "" : p.stack.back();
    p.stack.push_back(n);
    auto get = [&](const char* a) {
        const char* v = attr(atts, a);
        return v ? std::string(v) : std::string();
    };
    if (n == "VTKFile" && p.stack.size() == 1) {
        p.type = get("type");
        if (attr(atts, "byte_order")) p.byteOrder = get("byte_order");
        if (attr(atts, "header_type")) p.headerType = get("header_type");
        p.compressor = get("compressor");
    } else if (n == "ImageData" && parent == "VTKFile") {
        p.sawImageData = true;
        p.wholeExtent = get("WholeExtent");
        p.spacing = get("Spacing");
        p.origin = get("Origin");
        p.direction = get("Direction");
    } else if (n == "Piece" && parent == "ImageData") {
        ++p.pieces;
        if (p.pieces == 1) p.pieceExtent = get("Extent");
    } else if (n == "PointData" && parent == "Piece") {
        if (p.pieces == 1) p.scalars = get("Scalars");
    } else if (n == "DataArray" && (parent == "PointData" || parent == "CellData")) {
        if (parent == "CellData") {
            ++p.cellArrays;
            return;
        }
        if (p.pieces != 1) return;
        ArrayInfo a;
        a.inPointData = true;
        a.name = get("Name");
        a.type = get("type");
        a.format = get("format");
        if (const char* o = attr(atts, "offset")) {
            auto v = text::parseUint(o);
            if (!v) {
                p.error = "DataArray '" + a.name + "': offset '" + o + "' is not a byte offset";
                XML_StopParser(p.parser, XML_FALSE);
                return;
            }
            a.offset = *v;
            a.hasOffset = true;
        }
        if (const char* c = attr(atts, "NumberOfComponents")) {
            auto v = text::parseUint(c);
            a.components = v ? *v : 0;
        }
        a.contentBegin = uint64_t(XML_GetCurrentByteIndex(p.parser)) +
                         uint64_t(XML_GetCurrentByteCount(p.parser));
        a.contentEnd = a.contentBegin;  // an empty element <DataArray .../>
        p.open = a;
    } else if (n == "AppendedData" && parent == "VTKFile") {
        p.appended = true;
        p.appendedEncoding = get("encoding");
        p.appendedTagEnd = uint64_t(XML_GetCurrentByteIndex(p.parser)) +
                           uint64_t(XML_GetCurrentByteCount(p.parser));
        XML_StopParser(p.parser, XML_FALSE);  // what follows '_' is not XML
    }
}

void XMLCALL onEnd(void* user, const XML_Char* name) {
    auto& p = *static_cast<Parsed*>(user);
    if (p.open && std::strcmp(name, "DataArray") == 0) {
        const uint64_t at = uint64_t(XML_GetCurrentByteIndex(p.parser));
        if (at > p.open->contentBegin) p.open->contentEnd = at;  // not <DataArray/>
        p.arrays.push_back(*p.open);
        p.open.reset();
    }
    if (!p.stack.empty()) p.stack.pop_back();
}

Result<Parsed> parseXml(const std::string& path) {
    auto in = openFileRange(path, 0, std::numeric_limits<uint64_t>::max());
    if (!in) return in.error();
    Parsed p;
    std::unique_ptr<std::remove_pointer_t<XML_Parser>, void (*)(XML_Parser)> parser(
        XML_ParserCreate(nullptr), XML_ParserFree);
    if (!parser) return fail(path, ": cannot create an XML parser");
    p.parser = parser.get();
    XML_SetUserData(p.parser, &p);
    XML_SetElementHandler(p.parser, onStart, onEnd);
    std::vector<char> buf(64 << 10);
    for (;;) {
        auto r = (*in)->readSome(buf.data(), buf.size());
        if (!r) return r.error();
        const bool last = *r == 0;
        if (XML_Parse(p.parser, buf.data(), int(*r), last) == XML_STATUS_ERROR) {
            if (XML_GetErrorCode(p.parser) == XML_ERROR_ABORTED) break;
            return fail(path, ": not well-formed XML at line ",
                        uint64_t(XML_GetCurrentLineNumber(p.parser)), ": ",
                        XML_ErrorString(XML_GetErrorCode(p.parser)));
        }
        if (last) break;
    }
    if (!p.error.empty()) return fail(path, ": ", p.error);
    return p;
}

std::optional<SampleType> vtkXmlType(const std::string& t) {
    if (t == "UInt8") return SampleType::kUint8;
    if (t == "Int8") return SampleType::kInt8;
    if (t == "UInt16") return SampleType::kUint16;
    if (t == "Int16") return SampleType::kInt16;
    if (t == "UInt32") return SampleType::kUint32;
    if (t == "Int32") return SampleType::kInt32;
    if (t == "Float32") return SampleType::kFloat32;
    if (t == "Float64") return SampleType::kFloat64;
    return std::nullopt;
}

// Base64 text from `in` as bytes. Blanks are skipped; '=' ends a quantum and decoding goes on
// (VTK encodes a compressed array's header and its data as two base64 runs); '<' ends the data
// (the closing tag of an appended section). Anything else is an error naming the byte.
class Base64Source final : public ByteSource {
public:
    Base64Source(std::string path, std::unique_ptr<ByteSource> in, uint64_t fileOffset)
        : path_(std::move(path)), in_(std::move(in)), at_(fileOffset), buf_(kChunk) {}

    Result<uint64_t> readSome(void* dst, uint64_t n) override {
        uint8_t* out = static_cast<uint8_t*>(dst);
        uint64_t got = 0;
        while (got < n) {
            if (outPos_ < outLen_) {
                out[got++] = pending_[outPos_++];
                continue;
            }
            if (ended_) break;
            if (pos_ == len_) {
                auto r = in_->readSome(buf_.data(), buf_.size());
                if (!r) return r.error();
                at_ += len_;
                len_ = *r;
                pos_ = 0;
                if (len_ == 0) {
                    VMDSM_TRY(flush());
                    ended_ = true;
                    continue;
                }
            }
            const char c = char(buf_[pos_]);
            const int v = value(c);
            if (v >= 0) {
                quantum_ = quantum_ << 6 | uint32_t(v);
                if (++count_ == 4) {
                    pending_[0] = uint8_t(quantum_ >> 16);
                    pending_[1] = uint8_t(quantum_ >> 8);
                    pending_[2] = uint8_t(quantum_);
                    outPos_ = 0;
                    outLen_ = 3;
                    quantum_ = 0;
                    count_ = 0;
                }
            } else if (c == '=') {
                VMDSM_TRY(flush());
            } else if (c == '<') {
                VMDSM_TRY(flush());
                ended_ = true;
            } else if (!(c == ' ' || c == '\n' || c == '\r' || c == '\t')) {
                return fail(path_, ": bad base64 data: character ",
                            (c >= 0x21 && c < 0x7f) ? "'" + std::string(1, c) + "'"
                                                    : "0x" + hex(uint8_t(c)),
                            " at byte ", at_ + pos_, " of the file");
            }
            ++pos_;
        }
        return got;
    }
    uint64_t inputBytes() const override { return in_->inputBytes(); }

private:
    static int value(char c) {
        if (c >= 'A' && c <= 'Z') return c - 'A';
        if (c >= 'a' && c <= 'z') return c - 'a' + 26;
        if (c >= '0' && c <= '9') return c - '0' + 52;
        if (c == '+') return 62;
        if (c == '/') return 63;
        return -1;
    }
    static std::string hex(uint8_t b) {
        const char* d = "0123456789abcdef";
        return std::string{d[b >> 4], d[b & 15]};
    }
    // A partial quantum before '=' or the end: 2 symbols give 1 byte, 3 give 2, 1 is an error.
    Status flush() {
        if (count_ == 0) return {};
        if (count_ == 1)
            return fail(path_, ": bad base64 data: a lone symbol before byte ", at_ + pos_,
                        " of the file (truncated?)");
        const uint32_t q = quantum_ << (6 * (4 - count_));
        pending_[0] = uint8_t(q >> 16);
        pending_[1] = uint8_t(q >> 8);
        outPos_ = 0;
        outLen_ = count_ - 1;
        quantum_ = 0;
        count_ = 0;
        return {};
    }

    std::string path_;
    std::unique_ptr<ByteSource> in_;
    uint64_t at_;  // file offset of buf_[0]
    std::vector<uint8_t> buf_;
    uint64_t pos_ = 0, len_ = 0;
    uint32_t quantum_ = 0;
    uint32_t count_ = 0;
    uint8_t pending_[3] = {0, 0, 0};
    uint32_t outPos_ = 0, outLen_ = 0;
    bool ended_ = false;
};

// Exactly n bytes from `in`, or an error that says how many there were.
Status readExactly(ByteSource& in, void* dst, uint64_t n, const std::string& path,
                   const std::string& what) {
    uint8_t* p = static_cast<uint8_t*>(dst);
    uint64_t got = 0;
    while (got < n) {
        auto r = in.readSome(p + got, n - got);
        if (!r) return r.error();
        if (*r == 0)
            return fail(path, ": truncated: ", what, " ends after ", got, " of ", n, " bytes");
        got += *r;
    }
    return {};
}

struct BlockLayout {
    bool compressed = false;
    uint64_t headerBytes = 0;  // bytes of the header itself
    uint64_t dataBytes = 0;    // uncompressed array bytes
    uint64_t blockSize = 0, lastBlock = 0;
    std::vector<uint64_t> compSizes;
};

// The VTK binary header at the start of `in`.
Result<BlockLayout> readBlockHeader(ByteSource& in, const std::string& path,
                                    const std::string& array, bool compressed, bool uint64Header,
                                    bool bigEndian) {
    const uint64_t w = uint64Header ? 8 : 4;
    auto word = [&](uint64_t& out, const std::string& what) -> Status {
        uint8_t b[8] = {};
        VMDSM_TRY(readExactly(in, b, w, path, "the header of DataArray '" + array + "' (" + what + ")"));
        uint64_t v = 0;
        for (uint64_t i = 0; i < w; ++i) v |= uint64_t(b[bigEndian ? w - 1 - i : i]) << (8 * i);
        out = v;
        return {};
    };
    BlockLayout L;
    L.compressed = compressed;
    if (!compressed) {
        VMDSM_TRY(word(L.dataBytes, "byte count"));
        L.headerBytes = w;
        return L;
    }
    uint64_t blocks = 0;
    VMDSM_TRY(word(blocks, "number of blocks"));
    VMDSM_TRY(word(L.blockSize, "block size"));
    VMDSM_TRY(word(L.lastBlock, "last block size"));
    if (blocks > (uint64_t(1) << 32))
        return fail(path, ": DataArray '", array, "': ", blocks, " compressed blocks is implausible");
    if (blocks > 0 && (L.blockSize == 0 || L.blockSize > kMaxBlock))
        return fail(path, ": DataArray '", array, "': block size ", L.blockSize,
                    " is 0 or larger than ", kMaxBlock, " bytes");
    if (L.lastBlock > L.blockSize)
        return fail(path, ": DataArray '", array, "': last block size ", L.lastBlock,
                    " exceeds the block size ", L.blockSize);
    // The sizes are read one by one, not allocated for the count up front: a header of a few
    // bytes may claim 2^32 blocks, and only the file's own length bounds what it lists.
    for (uint64_t k = 0; k < blocks; ++k) {
        uint64_t size = 0;
        VMDSM_TRY(word(size, "compressed size of block " + std::to_string(k)));
        if (size > kMaxBlock + kMaxBlock / 8)
            return fail(path, ": DataArray '", array, "': block ", k, " has compressed size ",
                        size, ", larger than any block can be");
        L.compSizes.push_back(size);
    }
    L.headerBytes = w * (3 + blocks);
    L.dataBytes = blocks == 0 ? 0 : (blocks - 1) * L.blockSize + (L.lastBlock ? L.lastBlock : L.blockSize);
    return L;
}

// The array's bytes after its header: passed through, or inflated block by block.
class BlockSource final : public ByteSource {
public:
    BlockSource(std::string path, std::string array, std::unique_ptr<ByteSource> in, BlockLayout L)
        : path_(std::move(path)), array_(std::move(array)), in_(std::move(in)), L_(std::move(L)) {}

    Result<uint64_t> readSome(void* dst, uint64_t n) override {
        if (!L_.compressed) {
            n = std::min(n, L_.dataBytes - done_);
            if (n == 0) return uint64_t(0);
            auto r = in_->readSome(dst, n);
            if (!r) return r.error();
            done_ += *r;
            return *r;
        }
        if (pos_ == block_.size()) {
            if (next_ == L_.compSizes.size()) return uint64_t(0);
            VMDSM_TRY(inflateBlock(next_++));
        }
        const uint64_t k = std::min<uint64_t>(n, block_.size() - pos_);
        std::memcpy(dst, block_.data() + pos_, k);
        pos_ += k;
        return k;
    }
    uint64_t inputBytes() const override { return in_->inputBytes(); }

private:
    Status inflateBlock(uint64_t k) {
        const uint64_t want = k + 1 == L_.compSizes.size() && L_.lastBlock ? L_.lastBlock : L_.blockSize;
        const std::string who = path_ + ": DataArray '" + array_ + "', compressed block " +
                                std::to_string(k) + " of " + std::to_string(L_.compSizes.size());
        comp_.resize(L_.compSizes[k]);
        VMDSM_TRY(readExactly(*in_, comp_.data(), comp_.size(), path_,
                              "DataArray '" + array_ + "', compressed block " + std::to_string(k)));
        block_.resize(want);
        uLongf outLen = uLongf(want);
        uLong inLen = uLong(comp_.size());
        const int rc = ::uncompress2(block_.data(), &outLen, comp_.data(), &inLen);
        if (rc == Z_BUF_ERROR && outLen == want)
            return fail(who, ": inflates to more than the block size ", want,
                        " (wrong block or compressed size?)");
        if (rc == Z_DATA_ERROR || rc == Z_BUF_ERROR)
            return fail(who, ": corrupt zlib data or wrong compressed size ", comp_.size(),
                        " (zlib: ", rc == Z_DATA_ERROR ? "invalid or incomplete stream" : "no room", ")");
        if (rc != Z_OK) return fail(who, ": zlib error ", rc);
        if (inLen != comp_.size())
            return fail(who, ": the zlib stream ends after ", inLen, " of its stated compressed size ",
                        comp_.size(), " bytes (wrong compressed size)");
        if (outLen != want)
            return fail(who, ": inflates to ", outLen, " bytes, not the ", want,
                        " the header gives (wrong block size)");
        pos_ = 0;
        return {};
    }

    std::string path_, array_;
    std::unique_ptr<ByteSource> in_;
    BlockLayout L_;
    std::vector<uint8_t> comp_, block_;
    uint64_t pos_ = 0, done_ = 0, next_ = 0;
};

Result<std::array<int64_t, 6>> parseExtent(const std::string& path, const std::string& what,
                                           const std::string& v) {
    const auto t = text::splitWhitespace(v);
    if (t.size() != 6) return fail(path, ": ", what, " '", v, "' is not six integers");
    std::array<int64_t, 6> e{};
    for (int i = 0; i < 6; ++i) {
        auto x = text::parseInt(t[size_t(i)]);
        if (!x) return fail(path, ": ", what, " '", v, "': ", x.message());
        e[size_t(i)] = *x;
    }
    for (int a = 0; a < 3; ++a)
        if (e[size_t(2 * a + 1)] < e[size_t(2 * a)])
            return fail(path, ": ", what, " '", v, "' is empty along axis ", a);
    return e;
}

// Where the chosen array's bytes are, and how to decode them.
struct Plan {
    std::string path, array;
    SampleType type = SampleType::kUint8;
    bool ascii = false, base64 = false, compressed = false, uint64Header = false, big = false;
    uint64_t begin = 0, end = 0;  // file range of the encoded array (header included)
};

Result<std::unique_ptr<ByteSource>> openEncoded(const Plan& p) {
    auto in = openFileRange(p.path, p.begin, p.end);
    if (!in) return in.error();
    if (p.base64)
        return std::unique_ptr<ByteSource>(
            std::make_unique<Base64Source>(p.path, std::move(in.value()), p.begin));
    return std::move(in.value());
}

Result<std::unique_ptr<ByteSource>> openArray(const Plan& p, BlockLayout* layoutOut) {
    auto in = openEncoded(p);
    if (!in) return in.error();
    if (p.ascii) return asciiSamples(p.path, std::move(in.value()), p.type);
    auto L = readBlockHeader(**in, p.path, p.array, p.compressed, p.uint64Header, p.big);
    if (!L) return L.error();
    if (layoutOut) *layoutOut = *L;
    return std::unique_ptr<ByteSource>(
        std::make_unique<BlockSource>(p.path, p.array, std::move(in.value()), std::move(L.value())));
}

}  // namespace

Result<ImportSource> importVtkXml(const std::string& path, const std::string& arrayName) {
    auto parsed = parseXml(path);
    if (!parsed) return parsed.error();
    const Parsed& x = *parsed;
    if (x.type.empty()) return fail(path, ": no <VTKFile> element: not a VTK XML file");
    if (x.type != "ImageData")
        return fail(path, ": VTKFile type '", x.type, "'; only ImageData (.vti) is read");
    if (!x.sawImageData) return fail(path, ": no <ImageData> element");
    if (x.pieces == 0) return fail(path, ": no <Piece> in <ImageData>");
    if (x.pieces > 1)
        return fail(path, ": ", x.pieces, " pieces; only single-piece image data is read");
    if (x.byteOrder != "LittleEndian" && x.byteOrder != "BigEndian")
        return fail(path, ": byte_order '", x.byteOrder, "' (LittleEndian or BigEndian)");
    if (x.headerType != "UInt32" && x.headerType != "UInt64")
        return fail(path, ": header_type '", x.headerType, "' (UInt32 or UInt64)");
    if (!x.compressor.empty() && x.compressor != "vtkZLibDataCompressor")
        return fail(path, ": compressor '", x.compressor,
                    "' is not supported (only vtkZLibDataCompressor)");
    auto whole = parseExtent(path, "WholeExtent", x.wholeExtent);
    if (!whole) return whole.error();
    if (!x.pieceExtent.empty()) {
        auto pe = parseExtent(path, "Piece Extent", x.pieceExtent);
        if (!pe) return pe.error();
        if (*pe != *whole)
            return fail(path, ": the piece's Extent '", x.pieceExtent,
                        "' is not the WholeExtent '", x.wholeExtent, "'");
    }

    // The array: named by the caller, else the PointData's Scalars, else the first
    // one-component array.
    const ArrayInfo* a = nullptr;
    std::string why;
    if (x.arrays.empty())
        return fail(path, ": no PointData DataArray",
                    x.cellArrays ? " (only CellData arrays, which are not read)" : "");
    auto names = [&] {
        std::string s;
        for (const ArrayInfo& i : x.arrays) s += (s.empty() ? "'" : ", '") + i.name + "'";
        return s;
    };
    const std::string want = !arrayName.empty() ? arrayName : x.scalars;
    if (!want.empty()) {
        for (const ArrayInfo& i : x.arrays)
            if (i.name == want) a = &i;
        if (!a)
            return fail(path, ": no PointData array named '", want, "' (",
                        arrayName.empty() ? "the Scalars attribute" : "--array",
                        "); the arrays are ", names());
    } else {
        for (const ArrayInfo& i : x.arrays)
            if (i.components == 1) {
                a = &i;
                break;
            }
        if (!a) return fail(path, ": no one-component PointData array; the arrays are ", names());
    }
    if (a->components != 1)
        return fail(path, ": DataArray '", a->name, "' has ", a->components,
                    " components; only scalar (one-component) arrays are read");
    auto type = vtkXmlType(a->type);
    if (!type)
        return fail(path, ": DataArray '", a->name, "' has type '", a->type,
                    "'; supported: (U)Int8, (U)Int16, (U)Int32, Float32, Float64");

    ImportSource s;
    s.format = "vti";
    s.headerPath = s.dataPath = path;
    for (int ax = 0; ax < 3; ++ax)
        s.dims[size_t(ax)] = uint64_t((*whole)[size_t(2 * ax + 1)] - (*whole)[size_t(2 * ax)] + 1);
    s.sampleType = *type;
    if (!x.spacing.empty()) {
        const auto t = text::splitWhitespace(x.spacing);
        if (t.size() != 3) return fail(path, ": Spacing '", x.spacing, "' is not three numbers");
        for (int ax = 0; ax < 3; ++ax) {
            auto v = text::parseDouble(t[size_t(ax)]);
            if (!v) return fail(path, ": Spacing '", x.spacing, "': ", v.message());
            s.spacing[size_t(ax)] = std::fabs(*v);
        }
    }
    if (!x.origin.empty()) s.notes.push_back("Origin '" + x.origin + "' is not applied");
    if (!x.direction.empty() && x.direction != "1 0 0 0 1 0 0 0 1")
        s.notes.push_back("Direction '" + x.direction + "' is not applied");

    Plan p;
    p.path = path;
    p.array = a->name;
    p.type = *type;
    p.big = x.byteOrder == "BigEndian";
    p.uint64Header = x.headerType == "UInt64";
    p.compressed = !x.compressor.empty();
    if (a->format == "ascii") {
        p.ascii = true;
        p.compressed = false;
        p.begin = a->contentBegin;
        p.end = a->contentEnd;
    } else if (a->format == "binary") {
        p.base64 = true;
        p.begin = a->contentBegin;
        p.end = a->contentEnd;
    } else if (a->format == "appended") {
        if (!x.appended) return fail(path, ": DataArray '", a->name, "' is appended but there is "
                                           "no <AppendedData>");
        if (!a->hasOffset) return fail(path, ": appended DataArray '", a->name, "' has no offset");
        if (x.appendedEncoding != "raw" && x.appendedEncoding != "base64")
            return fail(path, ": AppendedData encoding '", x.appendedEncoding,
                        "' (raw or base64)");
        // The data starts after the '_' that follows the tag (blanks before it allowed).
        auto tail = openFileRange(path, x.appendedTagEnd, x.appendedTagEnd + 4096);
        if (!tail) return tail.error();
        char buf[4096];
        auto r = (*tail)->readSome(buf, sizeof buf);
        if (!r) return r.error();
        uint64_t i = 0;
        while (i < *r && (buf[i] == ' ' || buf[i] == '\n' || buf[i] == '\r' || buf[i] == '\t')) ++i;
        if (i == *r || buf[i] != '_')
            return fail(path, ": no '_' at the start of <AppendedData> (byte ", x.appendedTagEnd + i,
                        ")");
        p.base64 = x.appendedEncoding == "base64";
        p.begin = x.appendedTagEnd + i + 1 + a->offset;
        p.end = std::numeric_limits<uint64_t>::max();
    } else {
        return fail(path, ": DataArray '", a->name, "' has format '", a->format,
                    "' (ascii, binary or appended)");
    }
    if (p.ascii) {
        s.byteOrder = std::endian::native == std::endian::little ? ByteOrder::kLittle : ByteOrder::kBig;
    } else {
        s.byteOrder = p.big ? ByteOrder::kBig : ByteOrder::kLittle;
    }
    s.encoding = p.ascii ? Encoding::kAscii : Encoding::kBinary;
    s.compression = p.compressed ? Compression::kGzip : Compression::kNone;
    s.decoder = [p]() -> Result<std::unique_ptr<ByteSource>> { return openArray(p, nullptr); };
    VMDSM_TRY(validateSource(s));

    // Read the binary header now, so that a size that does not match the extent is refused
    // before anything is written.
    uint64_t decoderBytes = 3 * kChunk;
    if (!p.ascii) {
        BlockLayout L;
        auto probe = openArray(p, &L);
        if (!probe) return probe.error();
        if (L.dataBytes != s.dataBytes())
            return fail(path, ": DataArray '", a->name, "' holds ", L.dataBytes,
                        " bytes but the extent ", s.dims[0], " x ", s.dims[1], " x ", s.dims[2],
                        " of ", sampleTypeName(s.sampleType), " needs ", s.dataBytes());
        if (L.compressed)
            decoderBytes += 2 * L.blockSize + L.blockSize / 8 + L.compSizes.size() * 8;
    }
    s.decoderBytes = decoderBytes;
    s.codec = "DataArray '" + a->name + "', " + a->format +
              (p.base64 && a->format == "appended" ? " base64" : "") +
              (p.compressed ? ", zlib blocks" : "");
    s.notes.push_back("array '" + a->name + "' (" + a->format + (p.compressed ? ", zlib" : "") +
                      ", header " + x.headerType + ")");
    return s;
}

}  // namespace vmdsm::volume
