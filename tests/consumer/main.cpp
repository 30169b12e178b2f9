#include <r4d/estimator.hpp>

#include <iostream>

int main() {
    const r4d::Box2D box(10, 20, 30, 60);
    std::cout << "consumer: r4d box height " << box.height() << "\n";
    return box.height() == 40 ? 0 : 1;
}
