// SHA-256 of bytes, through OpenSSL's EVP interface (libcrypto, already a dependency of
// src/net/auth.h), for comparing decoded voxels with the digests in the datasets' READMEs.
// One Sha256 per thread; not copyable (it owns an EVP_MD_CTX).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

struct evp_md_ctx_st;

namespace vmdsm::testutil {

class Sha256 {
public:
    Sha256();
    ~Sha256();
    Sha256(const Sha256&) = delete;
    Sha256& operator=(const Sha256&) = delete;

    void update(const void* data, size_t n);
    // The digest of everything passed to update, as 64 lowercase hex digits. Ends the hash:
    // call once.
    std::string hex();

private:
    evp_md_ctx_st* ctx_;
};

// The digest of `bytes` in one call.
std::string sha256Hex(std::string_view bytes);

}  // namespace vmdsm::testutil
