//! The crate's error type.

/// Errors of relief-viz.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum VizError {
    /// A heat map was asked for with no maps.
    #[error("no maps to draw")]
    NoPanels,
    /// Maps of one picture differ in size.
    #[error("maps differ in size: {0} x {1} and {2} x {3}")]
    SizeMismatch(usize, usize, usize, usize),
    /// Panel titles that do not match the panels one to one.
    #[error("{titles} titles for {panels} maps")]
    TitleCount {
        /// Number of titles given.
        titles: usize,
        /// Number of maps.
        panels: usize,
    },
    /// A picture of zero width or height.
    #[error("picture size {0} x {1} has no pixels")]
    EmptySize(usize, usize),
    /// A projection that cannot be drawn through.
    #[error("projection cannot be drawn through: {0}")]
    BadProjection(String),
    /// A mesh that cannot be drawn (a triangle past the vertices, normals
    /// not one per vertex).
    #[error("mesh cannot be drawn: {0}")]
    BadMesh(String),
}
