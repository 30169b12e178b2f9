#pragma once
// r4d::Error: the one exception type of the library. Its message always says what was wrong
// and where ("labels/000001.txt:3: field 'h' (9th): negative size -1.5").
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

namespace r4d {

class Error : public std::runtime_error {
public:
    // `where` names the place (file:line, function, tensor, field); `what` the rule broken.
    Error(std::string_view where, std::string_view what)
        : std::runtime_error(std::string(where) + ": " + std::string(what)), where_(where) {}

    const std::string& where() const noexcept { return where_; }

private:
    std::string where_;
};

namespace detail {
template <class... Parts>
std::string concat(Parts&&... parts) {
    std::ostringstream os;
    os.precision(9);
    (os << ... << std::forward<Parts>(parts));
    return os.str();
}
}  // namespace detail

// Throws r4d::Error(where, concat(parts...)) unless `condition` holds.
template <class... Parts>
void require(bool condition, std::string_view where, Parts&&... parts) {
    if (!condition) throw Error(where, detail::concat(std::forward<Parts>(parts)...));
}

}  // namespace r4d
