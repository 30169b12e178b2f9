// Must NOT compile: a fusion policy is no DistanceHead. The test expects the static_assert's line.
#include <r4d/estimator.hpp>

using Broken = r4d::Estimator<r4d::backbone::None, r4d::nodes<r4d::BoxEmbedding<8>>,
                              r4d::edges<r4d::GeoDistance<8>>, r4d::fusion::Mean, r4d::heads<r4d::fusion::Mean>>;

int main() {
    Broken b;
    (void)b;
}
