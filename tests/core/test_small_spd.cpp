#include <random>

#include <gtest/gtest.h>
#include <Eigen/Cholesky>

#include "poseservo/core/small_spd.hpp"

namespace poseservo {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

MatrixXd randomSpd(int n, std::mt19937& rng) {
  std::normal_distribution<double> normal;
  MatrixXd A(n, n);
  for (int i = 0; i < n * n; ++i) A(i) = normal(rng);
  return A * A.transpose() + 0.1 * MatrixXd::Identity(n, n);
}

TEST(SmallSpd, InverseAndSolvesMatchEigen) {
  std::mt19937 rng(7);
  for (int n : {1, 2, 7, 14, 19}) {
    const MatrixXd A = randomSpd(n, rng);
    MatrixXd L(n, n), Ainv(n, n);
    ASSERT_TRUE(spd::factor(A, L)) << "n = " << n;
    // Vector and matrix right-hand sides against Eigen's LLT.
    const Eigen::LLT<MatrixXd> llt(A);
    VectorXd b = VectorXd::LinSpaced(n, -1.0, 2.0);
    MatrixXd B = MatrixXd::Constant(n, n + 2, 0.5);
    B.leftCols(n) += MatrixXd::Identity(n, n);
    const VectorXd x = llt.solve(b);
    const MatrixXd X = llt.solve(B);
    MatrixXd BT = B.transpose();
    spd::solveInPlace(L, b);
    spd::solveInPlace(L, B);
    spd::solveRightInPlace(L, BT);  // B^T A^-1 = (A^-1 B)^T
    EXPECT_LT((BT - X.transpose()).norm(), 1e-10 * (1 + X.norm())) << "n = " << n;
    EXPECT_LT((b - x).norm(), 1e-10 * (1 + x.norm())) << "n = " << n;
    EXPECT_LT((B - X).norm(), 1e-10 * (1 + X.norm())) << "n = " << n;
    spd::invert(A, L, Ainv);
    EXPECT_LT((Ainv * A - MatrixXd::Identity(n, n)).norm(), 1e-9 * A.norm()) << "n = " << n;
    EXPECT_EQ(Ainv, Ainv.transpose()) << "n = " << n;
  }
}

TEST(SmallSpd, HalfSolvesAndLowerGramGiveTheQuadraticForm) {
  // With Y = X L^-T: Y Y^T = X A^-1 X^T (only its lower triangle is formed, the upper one of Q
  // is left alone), and Y L^-1 = X A^-1.
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  for (int n : {1, 3, 7, 9}) {
    const MatrixXd A = randomSpd(n, rng);
    MatrixXd L(n, n);
    ASSERT_TRUE(spd::factor(A, L)) << "n = " << n;
    const int m = 2 * n;
    MatrixXd X(m, n), Q(m, m);
    for (int i = 0; i < X.size(); ++i) X(i) = normal(rng);
    for (int i = 0; i < Q.size(); ++i) Q(i) = normal(rng);
    const MatrixXd XAinv = X * A.inverse();
    const MatrixXd expected = Q - XAinv * X.transpose();
    MatrixXd Y = X, Qg = Q;
    spd::solveRightTransposedInPlace(L, Y);
    spd::subtractLowerGram(Y, Qg);
    for (int c = 0; c < m; ++c)
      for (int r = 0; r < m; ++r) {
        if (r >= c)
          EXPECT_NEAR(Qg(r, c), expected(r, c), 1e-9 * (1 + expected.norm())) << r << ", " << c;
        else
          EXPECT_EQ(Qg(r, c), Q(r, c)) << r << ", " << c;  // the strict upper triangle untouched
      }
    spd::solveRightLowerInPlace(L, Y);
    EXPECT_LT((Y - XAinv).norm(), 1e-10 * (1 + XAinv.norm())) << "n = " << n;
  }
}

TEST(SmallSpd, HandFactor) {
  // [4 2; 2 5] = L L^T with L = [2 0; 1 2]; the factor stores 1 / L_jj on the diagonal.
  Eigen::Matrix2d A, L;
  A << 4, 2, 2, 5;
  ASSERT_TRUE(spd::factor(A, L));
  EXPECT_DOUBLE_EQ(L(0, 0), 0.5);
  EXPECT_DOUBLE_EQ(L(1, 0), 1.0);
  EXPECT_DOUBLE_EQ(L(1, 1), 0.5);
  Eigen::Vector2d b(2, 1);  // A^-1 = [5 -2; -2 4] / 16
  spd::solveInPlace(L, b);
  EXPECT_NEAR(b(0), (5 * 2 - 2 * 1) / 16.0, 1e-15);
  EXPECT_NEAR(b(1), (-2 * 2 + 4 * 1) / 16.0, 1e-15);
}

TEST(SmallSpd, RejectsIndefiniteAndNaN) {
  Eigen::Matrix2d indefinite, L, Ainv;
  indefinite << 1, 2, 2, 1;  // eigenvalues 3 and -1
  EXPECT_FALSE(spd::factor(indefinite, L));
  spd::invert(indefinite, L, Ainv);
  EXPECT_TRUE(Ainv.array().isNaN().all());
  Eigen::Matrix2d nan = Eigen::Matrix2d::Identity();
  nan(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(spd::factor(nan, L));
}

}  // namespace
}  // namespace poseservo
