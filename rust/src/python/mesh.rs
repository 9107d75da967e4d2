//! `cams._geom.Mesh`: the Python face of [`crate::Mesh`].

use std::sync::Arc;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::arrays::{as_rows, rows3_to_py, vec_to_py, Rows};
use super::errors::InvalidInputError;
use crate::batch::{cos_of_angle_degrees, unit_directions};
use crate::error::{try_collect, GeomError};
use crate::math::{point, pose_from_matrix, Pose};
use crate::metrics::{hand_part_frames, Axis, HandPartParams};
use crate::query::sdf::SignMode;
use crate::Mesh;

fn sign_mode(sign: &str) -> PyResult<SignMode> {
    match sign {
        "pseudonormal" => Ok(SignMode::PseudoNormal),
        "winding" => Ok(SignMode::Winding),
        other => Err(InvalidInputError::new_err(format!(
            "sign must be 'pseudonormal' or 'winding', got {other:?}"
        ))),
    }
}

fn points_arg<'py>(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Rows<'py, f64>> {
    Rows::extract(name, obj, 2, &[3], "(N, 3)", "float64")
}

/// A validated, welded triangle mesh (immutable, thread-safe).
#[pyclass(name = "Mesh", module = "cams._geom", frozen)]
pub struct PyMesh {
    mesh: Arc<Mesh>,
}

#[pymethods]
impl PyMesh {
    #[new]
    fn new(
        py: Python<'_>,
        vertices: &Bound<'_, PyAny>,
        faces: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let v = points_arg("vertices", vertices)?;
        let f = Rows::<i64>::extract("faces", faces, 2, &[3], "(F, 3)", "int64")?;
        let (v_rows, f_rows) = (as_rows::<f64, 3>(v.flat()?), as_rows::<i64, 3>(f.flat()?));
        let mesh = py.detach(|| Mesh::new(v_rows, f_rows))?;
        Ok(Self {
            mesh: Arc::new(mesh),
        })
    }

    /// Welded vertices, (V, 3) float64.
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows3_to_py(
            py,
            self.mesh
                .vertices()
                .iter()
                .map(|p| p.coords.into())
                .collect(),
        )
    }

    /// Kept faces, (F, 3) int64, indexing `vertices`.
    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let flat: Vec<i64> = self
            .mesh
            .faces()
            .iter()
            .flat_map(|f| f.map(i64::from))
            .collect();
        vec_to_py(py, flat).reshape([self.mesh.faces().len(), 3])
    }

    /// For each kept face, the input face it came from, (F,) int64.
    #[getter]
    fn source_faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        vec_to_py(
            py,
            self.mesh
                .source_faces()
                .iter()
                .map(|&i| i64::from(i))
                .collect(),
        )
    }

    /// For each input vertex, the welded vertex it became, `(V_in,)` int64.
    #[getter]
    fn welded_index<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        vec_to_py(
            py,
            self.mesh
                .welded_index()
                .iter()
                .map(|&i| i64::from(i))
                .collect(),
        )
    }

    /// Unit face normals, (F, 3).
    #[getter]
    fn face_normals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows3_to_py(
            py,
            self.mesh
                .face_normals()
                .iter()
                .map(|n| (*n).into())
                .collect(),
        )
    }

    /// Unit angle-weighted vertex normals, (V, 3).
    #[getter]
    fn vertex_normals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows3_to_py(
            py,
            self.mesh
                .vertex_normals()
                .iter()
                .map(|n| (*n).into())
                .collect(),
        )
    }

    /// Whether every edge has exactly two faces.
    #[getter]
    fn is_closed(&self) -> bool {
        self.mesh.is_closed()
    }

    /// Whether neighbouring faces agree on their orientation (and no edge has more than two).
    #[getter]
    fn is_oriented(&self) -> bool {
        self.mesh.is_oriented()
    }

    /// Signed enclosed volume.
    #[getter]
    fn signed_volume(&self) -> f64 {
        self.mesh.signed_volume()
    }

    /// Surface area.
    #[getter]
    fn area(&self) -> f64 {
        self.mesh.area()
    }

    /// Seconds the constructor took (validation, welding, normals, adjacency, BVH).
    #[getter]
    fn build_seconds(&self) -> f64 {
        self.mesh.build_seconds()
    }

    /// (mesh, winding tree): heap bytes the engine holds for this mesh, and for its
    /// winding-number tree (0 until the first winding query builds it).
    #[getter]
    fn heap_bytes(&self) -> (usize, usize) {
        self.mesh.heap_bytes()
    }

    /// Whether the winding-number tree has been built.
    #[getter]
    fn has_winding_tree(&self) -> bool {
        self.mesh.has_winding_tree()
    }

    /// Seconds the winding-number tree's build took, or None while it is not built.
    #[getter]
    fn winding_build_seconds(&self) -> Option<f64> {
        self.mesh.winding_build_seconds()
    }

    /// Builds the winding-number tree now if no winding query has yet; returns the seconds its
    /// build took.
    fn prepare_winding(&self, py: Python<'_>) -> f64 {
        let mesh = &self.mesh;
        py.detach(|| mesh.prepare_winding())
    }

    /// (2, 3) array: the bounding box's min and max corners.
    #[getter]
    fn bounds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let aabb = self.mesh.aabb();
        rows3_to_py(py, vec![aabb.mins.coords.into(), aabb.maxs.coords.into()])
    }

    /// Signed distance (negative inside): (distance (N,), closest (N,3), face (N,), normal (N,3)).
    ///
    /// No argument has a default: `cams.geometry` passes every value.
    #[allow(clippy::type_complexity)]
    fn signed_distance<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        sign: &str,
        max_distance: f64,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray2<f64>>,
    )> {
        let mode = sign_mode(sign)?;
        let p = points_arg("points", points)?;
        let rows = as_rows::<f64, 3>(p.flat()?);
        let mesh = &self.mesh;
        let out = py.detach(|| mesh.signed_distance_batch(rows, mode, max_distance))?;
        Ok((
            vec_to_py(py, out.distance),
            rows3_to_py(py, out.closest)?,
            vec_to_py(py, out.face),
            rows3_to_py(py, out.normal)?,
        ))
    }

    /// Generalized winding numbers, (N,).
    fn winding_number<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let p = points_arg("points", points)?;
        let rows = as_rows::<f64, 3>(p.flat()?);
        let mesh = &self.mesh;
        Ok(vec_to_py(
            py,
            py.detach(|| mesh.winding_number_batch(rows))?,
        ))
    }

    /// Contact projection: (point (N,3), normal (N,3), face (N,), distance (N,)).
    #[allow(clippy::type_complexity)]
    fn project_contact<'py>(
        &self,
        py: Python<'py>,
        positions: &Bound<'py, PyAny>,
        normals: &Bound<'py, PyAny>,
        max_angle: f64,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let p = points_arg("positions", positions)?;
        let n = points_arg("normals", normals)?;
        let (p_rows, n_rows) = (as_rows::<f64, 3>(p.flat()?), as_rows::<f64, 3>(n.flat()?));
        let mesh = &self.mesh;
        let out = py.detach(|| mesh.project_contact_batch(p_rows, n_rows, max_angle))?;
        Ok((
            rows3_to_py(py, out.point)?,
            rows3_to_py(py, out.normal)?,
            vec_to_py(py, out.face),
            vec_to_py(py, out.distance),
        ))
    }

    /// The contact patch of one query, or None: (vertex ids (K,), nearest vertex id).
    fn contact_patch<'py>(
        &self,
        py: Python<'py>,
        position: [f64; 3],
        normal: [f64; 3],
        max_angle: f64,
    ) -> PyResult<Option<(Bound<'py, PyArray1<i64>>, i64)>> {
        crate::error::check_finite_rows("position", &[position])?;
        let n = unit_directions("normal", &[normal])?;
        let cos_max = cos_of_angle_degrees(max_angle)?;
        let mesh = &self.mesh;
        let patch = py.detach(|| mesh.contact_patch(&point(position), &n[0], cos_max));
        Ok(patch.map(|p| {
            let ids = p.vertices.iter().map(|&v| i64::from(v)).collect();
            (vec_to_py(py, ids), i64::from(p.nearest))
        }))
    }

    /// Per-frame penetration, contact and torque kernels; returns a dict of arrays.
    ///
    /// `rigid_tolerance` bounds how far each pose's rotation block may be from orthonormal.
    #[allow(clippy::too_many_arguments)]
    fn hand_part_frames<'py>(
        &self,
        py: Python<'py>,
        hand: &Bound<'py, PyAny>,
        poses: &Bound<'py, PyAny>,
        axis_origin: Option<[f64; 3]>,
        axis_direction: Option<[f64; 3]>,
        penetration_depth: f64,
        contact_distance: f64,
        sign: &str,
        rigid_tolerance: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let params = HandPartParams {
            penetration_depth,
            contact_distance,
            sign: sign_mode(sign)?,
        };
        let h = Rows::<f64>::extract("hand", hand, 3, &[3], "(T, V, 3)", "float64")?;
        let m = Rows::<f64>::extract("poses", poses, 3, &[4, 4], "(T, 4, 4)", "float64")?;
        let (frames, vertices) = (h.shape()[0], h.shape()[1]);
        if m.shape()[0] != frames {
            return Err(super::errors::shape_error(format!(
                "poses has {} frames but hand has {frames}",
                m.shape()[0]
            )));
        }
        let poses: Vec<Pose> = as_rows::<f64, 16>(m.flat()?)
            .iter()
            .enumerate()
            .map(|(index, mat)| {
                pose_from_matrix(mat, rigid_tolerance).ok_or(GeomError::NotRigid {
                    name: "poses",
                    index,
                })
            })
            .collect::<Result<_, _>>()?;
        let axis = match (axis_origin, axis_direction) {
            (None, None) => None,
            (Some(o), Some(d)) => {
                crate::error::check_finite_rows("axis_origin", &[o])?;
                let direction = unit_directions("axis_direction", &[d])?[0];
                Some(Axis {
                    origin: point(o),
                    direction,
                })
            }
            _ => {
                return Err(InvalidInputError::new_err(
                    "give both axis_origin and axis_direction, or neither",
                ))
            }
        };
        let hand_rows = as_rows::<f64, 3>(h.flat()?);
        let mesh = &self.mesh;
        let out = py.detach(|| {
            hand_part_frames(mesh, hand_rows, vertices, &poses, axis.as_ref(), &params)
        })?;
        let reshape3 = |rows: Vec<[f64; 3]>| -> PyResult<_> {
            rows3_to_py(py, rows)?.reshape([frames, vertices, 3])
        };
        let dict = PyDict::new(py);
        dict.set_item(
            "depth",
            vec_to_py(py, out.depth).reshape([frames, vertices])?,
        )?;
        dict.set_item("penetrating_share", vec_to_py(py, out.penetrating_share))?;
        dict.set_item("max_depth", vec_to_py(py, out.max_depth))?;
        dict.set_item(
            "contact",
            vec_to_py(py, out.contact).reshape([frames, vertices])?,
        )?;
        let contact_points = try_collect(
            "the contact points",
            out.contact_points.iter().map(|p| p.coords.into()),
        )?;
        dict.set_item("contact_points", reshape3(contact_points)?)?;
        let contact_normals = try_collect(
            "the contact normals",
            out.contact_normals.iter().map(|n| (*n).into()),
        )?;
        dict.set_item("contact_normals", reshape3(contact_normals)?)?;
        if axis.is_some() {
            dict.set_item(
                "torque",
                vec_to_py(py, out.torque).reshape([frames, vertices])?,
            )?;
        }
        Ok(dict)
    }

    fn __repr__(&self) -> String {
        format!(
            "Mesh(vertices={}, faces={}, closed={}, oriented={})",
            self.mesh.vertices().len(),
            self.mesh.faces().len(),
            self.mesh.is_closed(),
            self.mesh.is_oriented()
        )
    }
}
