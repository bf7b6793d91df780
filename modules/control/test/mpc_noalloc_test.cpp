// Proof that MpcController::update() does not touch the heap once constructed: this
// target compiles the controller and the QP solver itself with EIGEN_RUNTIME_NO_MALLOC
// (and assertions on), and counts global operator new calls for everything else.
#ifndef EIGEN_RUNTIME_NO_MALLOC
#define EIGEN_RUNTIME_NO_MALLOC
#endif
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <atomic>
#include <cstdlib>
#include <new>

#include "tcmpc/control/mpc.h"
#include "tcmpc/testing/count_new.h"
#include "tcmpc/testing/no_malloc.h"

namespace tcmpc::control {
namespace {

TEST(MpcNoAlloc, GuardIsActive) {
  Eigen::internal::set_is_malloc_allowed(false);
  EXPECT_DEATH(
      {
        Eigen::VectorXd v(100);
        v.setZero();
      },
      tcmpc::testing::kEigenRuntimeMallocForbidden);
  Eigen::internal::set_is_malloc_allowed(true);
}

TEST(MpcNoAlloc, UpdateDoesNotAllocateOnAnyPath) {
  Eigen::Matrix4d L;
  L << 0.05, -1.0, 0.02, 0.3, 0.01, 0.03, -1.0, 0.0, -1.0, 0.02, 0.01, 0.0, 0.0, 0.0, 0.0, -1.0;
  const double ts = 1.0 / 30.0;
  for (const PredictionModel model :
       {PredictionModel::kIntegrator, PredictionModel::kVelocityLag}) {
    for (const InputSet set : {InputSet::kBox, InputSet::kSpeedPolytope})
    for (const StateSet state : {StateSet::kVisibility, StateSet::kCorners}) {
      for (MpcVariant v : {MpcVariant::kUnconstrained, MpcVariant::kInput, MpcVariant::kInputState,
                           MpcVariant::kTerminal}) {
        MpcSettings s;
        s.r_delta = Eigen::Vector4d::Constant(0.1);  // exercise the Delta-u terms too
        s.input_set = set;                           // and the speed rows and their projection
        s.model = model;                             // and the augmented prediction
        s.state_set = state;                         // and the corner rows, with the tilt
        s.tilt_prediction = state == StateSet::kCorners && model == PredictionModel::kVelocityLag;
        MpcController c(s, ts, v);
        Eigen::Vector4d e(0.3, -0.4, 2.5, 0.5);  // far: terminal set out of reach (softened)
        int softened = 0;
        for (int k = 0; k < 150; ++k) {
          const long before = tcmpc::testing::g_new_calls.load();
          Eigen::internal::set_is_malloc_allowed(false);
          ControlInput in{e, L};
          in.has_corners = state == StateSet::kCorners;
          in.corners << -0.2, -0.1, 0.1, -0.12, 0.12, 0.15, -0.18, 0.13;
          in.L_corners.setConstant(-0.5);
          in.corner_tilt.setConstant(0.3);
          const ControlOutput out = c.update(in);
          Eigen::internal::set_is_malloc_allowed(true);
          ASSERT_EQ(tcmpc::testing::g_new_calls.load(), before)
              << common::enumName(model) << " " << common::enumName(set) << " variant "
              << static_cast<int>(v) << " step " << k;
          softened += out.softened;
          e += ts * L * out.u;
        }
        if (v == MpcVariant::kTerminal) {
          EXPECT_GT(softened, 0);
        }
      }
    }
  }
}

}  // namespace
}  // namespace tcmpc::control
