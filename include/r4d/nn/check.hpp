#pragma once
// Input checks shared by the nn layers: a wrong width or a non-finite value raises r4d::Error
// naming the layer, the actual shape and what was expected ("[4 x 13] vs expected in=12").
#include <string_view>

#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"

namespace r4d::nn::detail {

// Returns `value` after checking that it is positive (for widths in constructors' initialisers).
inline Eigen::Index positive(Eigen::Index value, std::string_view where, std::string_view name) {
    require(value > 0, where, name, " must be positive, got ", value);
    return value;
}

template <class Derived>
void check_width(const Eigen::DenseBase<Derived>& x, Eigen::Index expected, std::string_view where,
                 std::string_view what = "in") {
    require(x.cols() == expected, where, "input ", shape_of(x), " vs expected ", what, "=", expected);
}

template <class A, class B>
void check_same_shape(const Eigen::DenseBase<A>& a, const Eigen::DenseBase<B>& b, std::string_view where,
                      std::string_view a_name, std::string_view b_name) {
    require(a.rows() == b.rows() && a.cols() == b.cols(), where, a_name, " ", shape_of(a), " vs ", b_name, " ",
            shape_of(b));
}

template <class Derived>
void check_input(const Eigen::DenseBase<Derived>& x, Eigen::Index expected_cols, std::string_view where) {
    check_width(x, expected_cols, where);
    require_finite(x, where);
}

}  // namespace r4d::nn::detail
