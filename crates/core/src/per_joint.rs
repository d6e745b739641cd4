//! [`PerJoint`]: the one per-joint container of the core (boom, arm, piler/tilt), with
//! conversions to and from joint-ordered arrays for the places that index by joint number.

use crate::reach::Joint;

/// One value per joint: boom, arm, piler (the piler joint is driven by the tilt cylinder).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PerJoint<T> {
    /// Boom (joint 1).
    pub boom: T,
    /// Arm (joint 2).
    pub arm: T,
    /// Piler tilt (joint 3).
    pub piler: T,
}

impl<T> PerJoint<T> {
    /// The same value for all joints.
    pub const fn splat(v: T) -> Self
    where
        T: Copy,
    {
        Self {
            boom: v,
            arm: v,
            piler: v,
        }
    }

    /// The three values in joint order.
    pub const fn as_array(&self) -> [&T; 3] {
        [&self.boom, &self.arm, &self.piler]
    }

    /// The three values in joint order, mutable.
    pub fn each_mut(&mut self) -> [&mut T; 3] {
        [&mut self.boom, &mut self.arm, &mut self.piler]
    }

    /// The three values in joint order, by value.
    ///
    /// ```
    /// use sheetpiler_core::per_joint::PerJoint;
    /// assert_eq!(PerJoint::from([1, 2, 3]).into_array(), [1, 2, 3]);
    /// ```
    pub fn into_array(self) -> [T; 3] {
        [self.boom, self.arm, self.piler]
    }

    /// The three values in joint order, by reference.
    pub fn iter(&self) -> core::array::IntoIter<&T, 3> {
        self.as_array().into_iter()
    }

    /// The three values in joint order, mutable.
    pub fn iter_mut(&mut self) -> core::array::IntoIter<&mut T, 3> {
        self.each_mut().into_iter()
    }

    /// Applies `f` to each value.
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> PerJoint<U> {
        PerJoint {
            boom: f(self.boom),
            arm: f(self.arm),
            piler: f(self.piler),
        }
    }

    /// The value of one joint.
    pub const fn get(&self, joint: Joint) -> &T {
        match joint {
            Joint::Boom => &self.boom,
            Joint::Arm => &self.arm,
            Joint::Tilt => &self.piler,
        }
    }

    /// The value of one joint, mutable.
    pub fn get_mut(&mut self, joint: Joint) -> &mut T {
        match joint {
            Joint::Boom => &mut self.boom,
            Joint::Arm => &mut self.arm,
            Joint::Tilt => &mut self.piler,
        }
    }
}

impl<T> From<[T; 3]> for PerJoint<T> {
    fn from([boom, arm, piler]: [T; 3]) -> Self {
        Self { boom, arm, piler }
    }
}

impl<T> IntoIterator for PerJoint<T> {
    type Item = T;
    type IntoIter = core::array::IntoIter<T, 3>;

    /// The three values in joint order.
    fn into_iter(self) -> Self::IntoIter {
        self.into_array().into_iter()
    }
}

impl<'a, T> IntoIterator for &'a PerJoint<T> {
    type Item = &'a T;
    type IntoIter = core::array::IntoIter<&'a T, 3>;

    /// The three values in joint order, by reference.
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<T> From<PerJoint<T>> for [T; 3] {
    fn from(p: PerJoint<T>) -> Self {
        p.into_array()
    }
}
