// The joints of the bench's model (model_file.hpp: every joint revolute about its z axis) as a
// Pinocchio joint collection of that one kind, plus the mimic joint that Pinocchio's model and
// data code asks the collection for. An algorithm instantiated on it is instantiated for two
// joint kinds instead of the default collection's 25: the routes compiled here (routes_fixed.cpp,
// routes_dual.cpp) build in about half the time, and each joint's dispatch has fewer cases.
#pragma once

#include <pinocchio/multibody.hpp>

template <typename _Scalar, int _Options>
struct JointCollectionRZTpl {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;
  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
  typedef pinocchio::JointModelMimicTpl<Scalar, Options, JointCollectionRZTpl> JointModelMimic;
  typedef boost::variant<JointModelRZ, boost::recursive_wrapper<JointModelMimic>>
      JointModelVariant;
  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
  typedef pinocchio::JointDataMimicTpl<Scalar, Options, JointCollectionRZTpl> JointDataMimic;
  typedef boost::variant<JointDataRZ, boost::recursive_wrapper<JointDataMimic>> JointDataVariant;
};

using RZModel = pinocchio::ModelTpl<double, 0, JointCollectionRZTpl>;
using RZData = pinocchio::DataTpl<double, 0, JointCollectionRZTpl>;
