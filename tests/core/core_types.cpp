#include <doctest/doctest.h>

#include <r4d/core.hpp>

#include <cmath>
#include <limits>

using namespace r4d;

TEST_CASE("Box2D validates its corners and computes geometry") {
    const Box2D b(10, 20, 50, 100);
    CHECK(b.width() == 40);
    CHECK(b.height() == 80);
    CHECK(b.center_x() == 30);
    CHECK(b.area() == 3200);
    CHECK_FALSE(b.empty());
    CHECK(Box2D(1, 1, 1, 5).empty());
    CHECK_THROWS_WITH_AS(Box2D(5, 0, 1, 1), doctest::Contains("inverted box"), r4d::Error);
    CHECK_THROWS_WITH_AS(Box2D(0, 0, std::numeric_limits<double>::quiet_NaN(), 1), doctest::Contains("finite"),
                         r4d::Error);
    CHECK_THROWS_WITH_AS(Box2D(0, 0, std::numeric_limits<double>::infinity(), 1), doctest::Contains("finite"),
                         r4d::Error);
    const Box2D u = b.united(Box2D(0, 30, 20, 120));
    CHECK(u == Box2D(0, 20, 50, 120));
    CHECK(b.intersection_area(Box2D(40, 90, 60, 200)) == 100);
    CHECK(b.intersection_area(Box2D(60, 0, 70, 10)) == 0);
    CHECK(Box2D(-5, -5, 2000, 10).clipped(1242, 375) == Box2D(0, 0, 1242, 10));
}

TEST_CASE("Camera projects with KITTI's P2") {
    Projection P;  // KITTI frame 000000's P2
    P << 7.070493e+02, 0, 6.040814e+02, 4.575831e+01, 0, 7.070493e+02, 1.805066e+02, -3.454157e-01, 0, 0, 1,
        4.981016e-03;
    const Camera cam(P);
    CHECK(cam.fx() == doctest::Approx(707.0493));
    CHECK(cam.cy() == doctest::Approx(180.5066));
    const Eigen::Vector2d px = cam.project({1.0, 1.5, 20.0});
    const double w = 20.0 + 4.981016e-03;
    CHECK(px.x() == doctest::Approx((707.0493 * 1.0 + 604.0814 * 20.0 + 45.75831) / w));
    CHECK(px.y() == doctest::Approx((707.0493 * 1.5 + 180.5066 * 20.0 - 0.3454157) / w));
    CHECK_THROWS_AS(cam.project({0, 0, -1}), r4d::Error);
    Projection bad = P;
    bad(0, 0) = -1;
    CHECK_THROWS_WITH_AS(Camera{bad}, doctest::Contains("focal"), r4d::Error);
}

TEST_CASE("Rng is reproducible and has the right moments") {
    Rng a(42), b(42), c(43);
    for (int i = 0; i < 10; ++i) CHECK(a() == b());
    CHECK(a() != c());
    Rng r(7);
    double sum = 0, sq = 0;
    const int n = 200000;
    for (int i = 0; i < n; ++i) {
        const double x = r.normal();
        sum += x;
        sq += x * x;
    }
    CHECK(std::abs(sum / n) < 0.01);
    CHECK(std::abs(sq / n - 1.0) < 0.02);
    for (int i = 0; i < 1000; ++i) {
        const double u = r.uniform();
        REQUIRE(u >= 0.0);
        REQUIRE(u < 1.0);
        REQUIRE(r.below(7) < 7);
    }
}

TEST_CASE("a frame's copies share its image; replacing one copy's image leaves the others") {
    Frame f;
    CHECK_FALSE(f.image);
    f.image = xt::ones<float>({4, 6, 3});  // from an expression
    REQUIRE(f.image.has_value());
    CHECK(f.image->shape()[1] == 6);
    const Frame copy = f;
    CHECK(copy.image->data() == f.image->data());  // no pixel copied
    f.image = Image(Image::shape_type{2, 2, 3});
    CHECK(copy.image->shape()[1] == 6);
    CHECK((*copy.image)(3, 5, 2) == 1.0f);
    f.image.reset();
    CHECK_FALSE(f.image.has_value());
    CHECK(copy.image);
    f.depth = std::nullopt;
    CHECK_FALSE(f.depth);
}

TEST_CASE("require_finite names the shape") {
    Matrix m = Matrix::Zero(2, 3);
    CHECK_NOTHROW(require_finite(m, "here"));
    m(1, 2) = std::numeric_limits<float>::quiet_NaN();
    CHECK_THROWS_WITH_AS(require_finite(m, "Linear::forward"), doctest::Contains("[2 x 3]"), r4d::Error);
}
