#include "base/json_reader.h"

namespace vmdsm::base {

namespace {

std::string shown(std::string_view path) { return path.empty() ? "value" : std::string(path); }

// Keys come from the input: a long one is cut so the message stays one line.
std::string clip(std::string_view key) {
    return key.size() > 40 ? std::string(key.substr(0, 40)) + "..." : std::string(key);
}

}  // namespace

std::string jsonPath(std::string_view parent, std::string_view key) {
    if (parent.empty()) return std::string(key);
    std::string s(parent);
    s += '.';
    s += key;
    return s;
}

std::string jsonPath(std::string_view parent, size_t index) {
    std::string s(parent);
    s += '[';
    s += std::to_string(index);
    s += ']';
    return s;
}

Result<nlohmann::json> parseJson(std::string_view text, std::string_view name) {
    try {
        return nlohmann::json::parse(text.begin(), text.end());
    } catch (const nlohmann::json::exception& e) {  // parse_error, or out_of_range: 1e400
        return fail(ErrorCode::kInvalidArgument, name, ": not valid JSON: ", e.what());
    }
}

Error jsonTypeError(std::string_view path, std::string_view what, const nlohmann::json& got) {
    return fail(ErrorCode::kInvalidArgument, shown(path), ": expected ", what, ", got ",
                got.type_name());
}

Result<JsonReader> JsonReader::object(const nlohmann::json& v, std::string path) {
    if (!v.is_object()) return jsonTypeError(path, "an object", v);
    return JsonReader(v, std::move(path));
}

const nlohmann::json* JsonReader::find(std::string_view key) const {
    auto it = j_->find(key);
    return it == j_->end() ? nullptr : &*it;
}

Status JsonReader::onlyKeys(std::initializer_list<std::string_view> known) const {
    for (const auto& item : j_->items()) {
        const std::string& key = item.key();
        bool ok = false;
        for (std::string_view k : known) ok = ok || k == key;
        if (ok) continue;
        std::string list;
        for (std::string_view k : known) {
            if (!list.empty()) list += ", ";
            list += k;
        }
        return fail(ErrorCode::kInvalidArgument, path_.empty() ? "" : path_ + ": ",
                    "unknown field \"", clip(key), "\" (known: ", list, ")");
    }
    return {};
}

Result<JsonReader> JsonReader::child(std::string_view key) const {
    const nlohmann::json* v = find(key);
    if (!v) return missing(key);
    return object(*v, pathOf(key));
}

Result<const nlohmann::json*> JsonReader::array(std::string_view key) const {
    const nlohmann::json* v = find(key);
    if (!v) return missing(key);
    if (!v->is_array()) return jsonTypeError(pathOf(key), "an array", *v);
    return v;
}

Error JsonReader::missing(std::string_view key) const {
    return fail(ErrorCode::kInvalidArgument, pathOf(key), ": missing");
}

}  // namespace vmdsm::base
