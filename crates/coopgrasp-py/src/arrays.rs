//! Argument types: arrays of real numbers ([`Real`]) and integers ([`Int`]).
//!
//! `PyArrayLike<f64, AllowTypeChange>` lets NumPy force-cast whatever it is given to float64:
//! a complex array lost its imaginary part with only a warning, strings were parsed and `None`
//! became NaN. [`Real`] accepts what holds real numbers — NumPy arrays and sequences of kind
//! bool, integer or float — and refuses complex, object, string and other dtypes with a
//! `TypeError` (pyo3 prefixes the argument's name); it then converts exactly as before.
use std::ops::Deref;

use numpy::ndarray::{Dimension, Ix1, Ix2, IxDyn};
use numpy::{
    AllowTypeChange, PyArrayDescrMethods, PyArrayLike, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::Borrowed;

/// An array-like of real numbers converted to float64 (see the module doc).
pub struct Real<'py, D: Dimension>(PyArrayLike<'py, f64, D, AllowTypeChange>);

/// A 1-D [`Real`].
pub type Real1<'py> = Real<'py, Ix1>;
/// A 2-D [`Real`].
pub type Real2<'py> = Real<'py, Ix2>;
/// A [`Real`] of any dimension.
pub type RealDyn<'py> = Real<'py, IxDyn>;

impl<'py, D: Dimension> Deref for Real<'py, D> {
    type Target = PyArrayLike<'py, f64, D, AllowTypeChange>;

    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

impl<'a, 'py, D: Dimension + 'py> FromPyObject<'a, 'py> for Real<'py, D> {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let check = |array: &Bound<'py, PyUntypedArray>| -> PyResult<()> {
            let dtype = array.dtype();
            match dtype.kind() {
                b'b' | b'i' | b'u' | b'f' => Ok(()),
                b'c' => Err(pyo3::exceptions::PyTypeError::new_err(format!(
                    "complex values are not accepted (dtype {dtype}): pass the real part explicitly"
                ))),
                _ => Err(pyo3::exceptions::PyTypeError::new_err(format!(
                    "expected real numbers, got an array of dtype {dtype}"
                ))),
            }
        };
        if let Ok(array) = ob.cast::<PyUntypedArray>() {
            check(&array)?;
        } else if !ob.is_instance_of::<pyo3::types::PyFloat>()
            && !ob.is_instance_of::<pyo3::types::PyInt>()
        {
            // A sequence: what NumPy makes of it without a dtype says what it holds.
            let numpy = numpy::get_array_module(ob.py())?;
            let array = numpy.call_method1("asarray", (ob,))?;
            check(array.cast::<PyUntypedArray>()?)?;
        }
        Ok(Self(ob.extract()?))
    }
}

/// An integer argument. pyo3 raises `OverflowError` for a Python int beyond the Rust type
/// (2**70 facets, a negative start sequence), which is neither a `ValueError` nor a
/// `CoopgraspError`; this takes any int that fits in 64 bits and makes the rest a `ValueError`
/// with the value. The range the argument allows is checked by its function.
#[derive(Debug, Clone, Copy)]
pub struct Int(pub i64);

impl<'a, 'py> FromPyObject<'a, 'py> for Int {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        match ob.extract::<i64>() {
            Ok(v) => Ok(Int(v)),
            Err(e) if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(ob.py()) => {
                Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "{} is out of range (an integer within ±9.2e18 is expected)",
                    ob.repr()?
                )))
            }
            Err(e) => Err(e),
        }
    }
}
