// TIFF stacks through libtiff (importers.h): a multi-page TIFF (one page per z-slice) or a
// directory of single-page TIFFs (one file per z-slice, in natural name order). Every page must
// have the first page's width, height and sample type, one sample per pixel. Pages are decoded
// one at a time (strips or tiles, any codec libtiff was built with) into a one-page buffer, so
// memory is one page plus libtiff's buffers whatever the number of pages.
//
// libtiff's messages are caught per handle (TIFFOpenExt with error and warning handlers, libtiff
// ≥ 4.5), never printed, and put into the error that names the file and the page.
#include <tiffio.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "volume/importers/importers.h"
#include "volume/importers/text_fields.h"
#include "volume/series_inputs.h"  // naturalLess

namespace vmdsm::volume {

namespace {

namespace fs = std::filesystem;

// The last message libtiff reported for one handle.
struct Messages {
    std::string error, warning;
};

int onError(TIFF*, void* user, const char* module, const char* fmt, va_list ap) {
    char buf[512];
    std::vsnprintf(buf, sizeof buf, fmt, ap);
    auto* m = static_cast<Messages*>(user);
    m->error = module && *module ? std::string(module) + ": " + buf : std::string(buf);
    return 1;  // handled: not printed
}

int onWarning(TIFF*, void* user, const char*, const char* fmt, va_list ap) {
    char buf[512];
    std::vsnprintf(buf, sizeof buf, fmt, ap);
    static_cast<Messages*>(user)->warning = buf;
    return 1;
}

// One open TIFF file and the messages libtiff gave for it. Movable, not copyable.
class TiffFile {
public:
    static Result<TiffFile> open(const std::string& path) {
        TiffFile f;
        f.path_ = path;
        f.msg_ = std::make_unique<Messages>();
        TIFFOpenOptions* o = TIFFOpenOptionsAlloc();
        TIFFOpenOptionsSetErrorHandlerExtR(o, onError, f.msg_.get());
        TIFFOpenOptionsSetWarningHandlerExtR(o, onWarning, f.msg_.get());
        // "m": read with read(2), not through a mapping of the whole file, whose touched pages
        // would count as resident memory past the bricker's bound (--memory).
        f.tif_ = TIFFOpenExt(path.c_str(), "rm", o);
        TIFFOpenOptionsFree(o);
        if (!f.tif_) {
            std::error_code ec;
            if (!fs::exists(path, ec)) return fail(path, ": no such file");
            return fail(path, ": not a readable TIFF file (libtiff: ",
                        f.msg_->error.empty() ? "cannot open" : f.msg_->error, ")");
        }
        return f;
    }
    TiffFile() = default;
    TiffFile(TiffFile&& o) noexcept
        : path_(std::move(o.path_)), tif_(std::exchange(o.tif_, nullptr)), msg_(std::move(o.msg_)) {}
    TiffFile& operator=(TiffFile&& o) noexcept {
        std::swap(path_, o.path_);
        std::swap(tif_, o.tif_);
        std::swap(msg_, o.msg_);
        return *this;
    }
    ~TiffFile() {
        if (tif_) TIFFClose(tif_);
    }
    TIFF* get() const { return tif_; }
    const std::string& path() const { return path_; }
    // libtiff's last error, "" if none.
    std::string lastError() const { return msg_ ? msg_->error : std::string(); }

private:
    std::string path_;
    TIFF* tif_ = nullptr;
    std::unique_ptr<Messages> msg_;  // stable address: libtiff keeps the pointer
};

struct PageInfo {
    uint32_t width = 0, height = 0;
    SampleType type = SampleType::kUint8;
    bool tiled = false;
    uint32_t tileWidth = 0, tileHeight = 0, rowsPerStrip = 0;
    uint16_t compression = 1;
    uint64_t bufferBytes = 0;  // one strip or tile, decoded
    bool reduced = false;      // a thumbnail or pyramid level (NewSubfileType bit 0)
    bool minIsWhite = false;
    bool sameShape(const PageInfo& o) const {
        return width == o.width && height == o.height && type == o.type;
    }
};

std::string pageName(const std::string& path, uint32_t page, bool multiPage) {
    return multiPage ? path + ": page " + std::to_string(page) : path;
}

// The current directory's layout, or why it is not a scalar image this importer reads.
Result<PageInfo> readPageInfo(const TiffFile& f, uint32_t page, bool multiPage) {
    TIFF* t = f.get();
    const std::string who = pageName(f.path(), page, multiPage);
    PageInfo p;
    uint16_t spp = 1, bps = 1, fmt = SAMPLEFORMAT_UINT, photometric = PHOTOMETRIC_MINISBLACK;
    uint32_t subfile = 0;
    if (!TIFFGetField(t, TIFFTAG_IMAGEWIDTH, &p.width) ||
        !TIFFGetField(t, TIFFTAG_IMAGELENGTH, &p.height))
        return fail(who, ": no ImageWidth/ImageLength");
    TIFFGetFieldDefaulted(t, TIFFTAG_SAMPLESPERPIXEL, &spp);
    TIFFGetFieldDefaulted(t, TIFFTAG_BITSPERSAMPLE, &bps);
    TIFFGetFieldDefaulted(t, TIFFTAG_SAMPLEFORMAT, &fmt);
    TIFFGetField(t, TIFFTAG_PHOTOMETRIC, &photometric);
    TIFFGetField(t, TIFFTAG_COMPRESSION, &p.compression);
    if (TIFFGetField(t, TIFFTAG_SUBFILETYPE, &subfile)) p.reduced = (subfile & FILETYPE_REDUCEDIMAGE) != 0;
    if (spp != 1)
        return fail(who, ": ", spp, " samples per pixel (RGB or multi-channel); only one-sample "
                         "(grey-scale) pages are read");
    if (photometric != PHOTOMETRIC_MINISBLACK && photometric != PHOTOMETRIC_MINISWHITE)
        return fail(who, ": photometric interpretation ", photometric,
                    " (palette, colour or mask) is not a scalar image");
    std::optional<SampleType> type;
    if (fmt == SAMPLEFORMAT_UINT) {
        if (bps == 8) type = SampleType::kUint8;
        if (bps == 16) type = SampleType::kUint16;
        if (bps == 32) type = SampleType::kUint32;
    } else if (fmt == SAMPLEFORMAT_INT) {
        if (bps == 8) type = SampleType::kInt8;
        if (bps == 16) type = SampleType::kInt16;
        if (bps == 32) type = SampleType::kInt32;
    } else if (fmt == SAMPLEFORMAT_IEEEFP) {
        if (bps == 32) type = SampleType::kFloat32;
        if (bps == 64) type = SampleType::kFloat64;
    }
    if (!type) {
        static const char* kFormats[] = {"?", "unsigned", "signed", "float", "void", "complex int",
                                         "complex float"};
        return fail(who, ": ", bps, "-bit ", fmt < 7 ? kFormats[fmt] : "unknown-format",
                    " samples; supported: 8/16/32-bit unsigned or signed integers, 32/64-bit "
                    "floats");
    }
    p.type = *type;
    p.minIsWhite = photometric == PHOTOMETRIC_MINISWHITE;
    p.tiled = TIFFIsTiled(t) != 0;
    if (p.tiled) {
        TIFFGetField(t, TIFFTAG_TILEWIDTH, &p.tileWidth);
        TIFFGetField(t, TIFFTAG_TILELENGTH, &p.tileHeight);
        if (p.tileWidth == 0 || p.tileHeight == 0) return fail(who, ": tiles of size 0");
        p.bufferBytes = TIFFTileSize64(t);
    } else {
        TIFFGetFieldDefaulted(t, TIFFTAG_ROWSPERSTRIP, &p.rowsPerStrip);
        p.rowsPerStrip = std::clamp<uint32_t>(p.rowsPerStrip, 1, p.height);
        p.bufferBytes = TIFFStripSize64(t);
    }
    if (p.bufferBytes == 0) return fail(who, ": cannot compute the strip or tile size");
    return p;
}

// One z-slice: a page of a file. Pages of one multi-page file are consecutive.
struct Slice {
    uint32_t file = 0;  // index into files
    uint32_t page = 0;  // directory number in that file
};

struct Stack {
    std::vector<std::string> files;
    std::vector<Slice> slices;
    PageInfo first;
    bool multiPage = false;
};

// Decodes the stack page by page.
class TiffDecoder final : public PlaneByteSource {
public:
    explicit TiffDecoder(std::shared_ptr<const Stack> stack)
        : PlaneByteSource(stack->slices.size()),
          st_(std::move(stack)),
          planeBytes_(uint64_t(st_->first.width) * st_->first.height * sampleSize(st_->first.type)) {}

private:
    Status decodePlane(size_t i) override { return decode(st_->slices[i]); }
    Status open(const Slice& s) {
        if (file_.get() && openFile_ == s.file) return {};
        auto f = TiffFile::open(st_->files[s.file]);
        if (!f) return f.error();
        file_ = std::move(f.value());
        openFile_ = s.file;
        return {};
    }

    Status decode(const Slice& s) {
        VMDSM_TRY(open(s));
        TIFF* t = file_.get();
        const std::string who = pageName(file_.path(), s.page, st_->multiPage);
        if (TIFFCurrentDirectory(t) != s.page && !TIFFSetDirectory(t, tdir_t(s.page)))
            return fail(who, ": cannot read the page's directory (libtiff: ", file_.lastError(), ")");
        auto info = readPageInfo(file_, s.page, st_->multiPage);
        if (!info) return info.error();
        const PageInfo& p = *info;
        if (!p.sameShape(st_->first))
            return fail(who, ": changed while being read (now ", p.width, " x ", p.height, " ",
                        sampleTypeName(p.type), ")");
        if (plane_.empty()) plane_.resize(planeBytes_);
        const uint64_t rowBytes = uint64_t(p.width) * sampleSize(p.type);
        auto corrupt = [&](const char* what, uint32_t index) {
            const std::string e = file_.lastError();
            return fail(who, ": corrupt or truncated ", what, " ", index, " (libtiff: ",
                        e.empty() ? "no data" : e, ")");
        };
        if (!p.tiled) {
            const uint32_t strips = TIFFNumberOfStrips(t);
            for (uint32_t k = 0; uint64_t(k) * p.rowsPerStrip < p.height; ++k) {
                if (k >= strips) return corrupt("strip", k);
                const uint64_t rows = std::min<uint64_t>(p.rowsPerStrip, p.height - uint64_t(k) * p.rowsPerStrip);
                const tmsize_t want = tmsize_t(rows * rowBytes);
                const tmsize_t got = TIFFReadEncodedStrip(
                    t, k, plane_.data() + uint64_t(k) * p.rowsPerStrip * rowBytes, want);
                if (got != want) return corrupt("strip", k);
                input_ += TIFFGetStrileByteCount(t, k);
            }
            return {};
        }
        tile_.resize(p.bufferBytes);
        const uint64_t tileRow = uint64_t(p.tileWidth) * sampleSize(p.type);
        for (uint32_t y = 0; y < p.height; y += p.tileHeight)
            for (uint32_t x = 0; x < p.width; x += p.tileWidth) {
                const uint32_t k = TIFFComputeTile(t, x, y, 0, 0);
                if (TIFFReadEncodedTile(t, k, tile_.data(), tmsize_t(tile_.size())) < 0)
                    return corrupt("tile", k);
                input_ += TIFFGetStrileByteCount(t, k);
                const uint64_t w = std::min(p.tileWidth, p.width - x) * sampleSize(p.type);
                const uint32_t h = std::min(p.tileHeight, p.height - y);
                for (uint32_t r = 0; r < h; ++r)
                    std::memcpy(plane_.data() + (uint64_t(y) + r) * rowBytes + x * sampleSize(p.type),
                                tile_.data() + r * tileRow, w);
            }
        return {};
    }

    std::shared_ptr<const Stack> st_;
    uint64_t planeBytes_;
    std::vector<uint8_t> tile_;
    TiffFile file_;
    uint32_t openFile_ = 0;
};

bool isTiffName(const std::string& name) {
    return text::endsWith(name, ".tif") || text::endsWith(name, ".tiff");
}

// The pages of one multi-page file (reduced-resolution pages skipped).
Status scanMultiPage(Stack& st, std::vector<std::string>& notes) {
    auto f = TiffFile::open(st.files[0]);
    if (!f) return f.error();
    uint32_t skipped = 0;
    for (uint32_t page = 0;; ++page) {
        auto p = readPageInfo(*f, page, true);
        if (!p) return p.error();
        if (p->reduced) {
            ++skipped;
        } else if (st.slices.empty()) {
            st.first = *p;
            st.slices.push_back({0, page});
        } else {
            if (!p->sameShape(st.first))
                return fail(st.files[0], ": page ", page, " is ", p->width, " x ", p->height, " ",
                            sampleTypeName(p->type), " but page ", st.slices[0].page, " is ",
                            st.first.width, " x ", st.first.height, " ",
                            sampleTypeName(st.first.type), "; every page must match");
            st.slices.push_back({0, page});
            st.first.bufferBytes = std::max(st.first.bufferBytes, p->bufferBytes);
        }
        if (!TIFFReadDirectory(f->get())) {
            const std::string e = f->lastError();
            if (!e.empty())
                return fail(st.files[0], ": cannot read the directory after page ", page,
                            " (libtiff: ", e, ")");
            break;
        }
    }
    if (st.slices.empty()) return fail(st.files[0], ": no full-resolution page");
    if (skipped) notes.push_back(std::to_string(skipped) + " reduced-resolution pages skipped");
    st.multiPage = st.slices.size() > 1 || skipped > 0;
    return {};
}

Status scanDirectory(const std::string& dir, Stack& st) {
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.empty() || name[0] == '.' || !isTiffName(name)) continue;
        if (!it->is_regular_file(ec)) continue;
        st.files.push_back(it->path().string());
    }
    if (ec) return fail(dir, ": cannot list the directory: ", ec.message());
    if (st.files.empty()) return fail(dir, ": no .tif or .tiff files in the directory");
    std::sort(st.files.begin(), st.files.end(), [](const std::string& a, const std::string& b) {
        return naturalLess(fs::path(a).filename().string(), fs::path(b).filename().string());
    });
    for (uint32_t i = 0; i < st.files.size(); ++i) {
        auto f = TiffFile::open(st.files[i]);
        if (!f) return fail(f.message(), " (file ", i + 1, " of ", st.files.size(), " in ", dir, ")");
        auto p = readPageInfo(*f, 0, false);
        if (!p) return p.error();
        if (i == 0) {
            st.first = *p;
        } else if (!p->sameShape(st.first)) {
            return fail(st.files[i], ": ", p->width, " x ", p->height, " ", sampleTypeName(p->type),
                        " but ", fs::path(st.files[0]).filename().string(), " is ",
                        st.first.width, " x ", st.first.height, " ", sampleTypeName(st.first.type),
                        "; every slice of the directory must match");
        }
        st.first.bufferBytes = std::max(st.first.bufferBytes, p->bufferBytes);
        if (TIFFReadDirectory(f->get()))
            return fail(st.files[i], ": has more than one page; a directory of TIFFs takes one page "
                                     "per file (import a multi-page file on its own)");
        st.slices.push_back({i, 0});
    }
    return {};
}

}  // namespace

Result<ImportSource> importTiff(const std::string& path) {
    auto st = std::make_shared<Stack>();
    ImportSource s;
    s.format = "tiff";
    s.headerPath = path;
    std::error_code ec;
    const bool dir = fs::is_directory(path, ec);
    if (dir) {
        VMDSM_TRY(scanDirectory(path, *st));
    } else {
        st->files.push_back(path);
        VMDSM_TRY(scanMultiPage(*st, s.notes));
    }
    s.dataPath = st->files[0];
    s.dims = {st->first.width, st->first.height, st->slices.size()};
    s.sampleType = st->first.type;
    s.byteOrder = std::endian::native == std::endian::little ? ByteOrder::kLittle : ByteOrder::kBig;
    s.codec = "libtiff, " + std::to_string(st->slices.size()) +
              (dir ? " files" : st->slices.size() == 1 ? " page" : " pages");
    // One decoded page, one strip or tile, and libtiff's raw (compressed) buffer of about the
    // same size.
    s.decoderBytes = s.dims[0] * s.dims[1] * sampleSize(s.sampleType) +
                     2 * st->first.bufferBytes + (uint64_t(1) << 20);
    s.notes.push_back("z-slices are " + std::string(dir ? "the directory's .tif/.tiff files in "
                                                          "natural name order"
                                                        : "the file's pages in order"));
    if (st->first.minIsWhite)
        s.notes.push_back("photometric MinIsWhite: values are stored as in the file, not inverted");
    s.notes.push_back("TIFF resolution tags are not applied (spacing 1 1 1 unless --spacing)");
    s.decoder = [st]() -> Result<std::unique_ptr<ByteSource>> {
        return std::unique_ptr<ByteSource>(std::make_unique<TiffDecoder>(st));
    };
    VMDSM_TRY(validateSource(s));
    return s;
}

}  // namespace vmdsm::volume
