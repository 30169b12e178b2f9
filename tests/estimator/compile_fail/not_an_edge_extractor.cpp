// Must NOT compile: a node extractor in edges<...> is no EdgeExtractor.
#include <r4d/estimator.hpp>

using Broken = r4d::Estimator<r4d::backbone::None, r4d::nodes<r4d::BoxEmbedding<8>>,
                              r4d::edges<r4d::BoxEmbedding<8>>, r4d::fusion::Mean, r4d::heads<r4d::AbsoluteHead>>;

int main() {
    Broken b;
    (void)b;
}
