//! A row-major image grid and the binary mask built on it.

use crate::GeomError;

/// A `width x height` image stored row-major: element `(col, row)` is at
/// `row * width + col`.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid<T> {
    width: usize,
    height: usize,
    data: Vec<T>,
}

impl<T: Clone> Grid<T> {
    /// A grid with every element set to `value`.
    pub fn filled(width: usize, height: usize, value: T) -> Self {
        Self {
            width,
            height,
            data: vec![value; width * height],
        }
    }
}

impl<T> Grid<T> {
    /// Wraps a row-major buffer; fails unless it holds `width * height` values.
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Result<Self, GeomError> {
        if data.len() != width * height {
            return Err(GeomError::SizeMismatch {
                width,
                height,
                expected: width * height,
                got: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Builds a grid by evaluating `f(col, row)` at every pixel.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> T) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for row in 0..height {
            for col in 0..width {
                data.push(f(col, row));
            }
        }
        Self {
            width,
            height,
            data,
        }
    }

    /// Width in pixels (number of columns).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels (number of rows).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// True for a grid without pixels.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Row-major index of `(col, row)`.
    #[inline]
    pub fn index(&self, col: usize, row: usize) -> usize {
        row * self.width + col
    }

    /// The row-major buffer.
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// The row-major buffer, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Consumes the grid, returning its buffer.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// A reference to element `(col, row)`, or `None` outside the grid.
    pub fn get_ref(&self, col: usize, row: usize) -> Option<&T> {
        (col < self.width && row < self.height).then(|| &self.data[row * self.width + col])
    }

    /// Sets element `(col, row)`; panics outside the grid.
    pub fn set(&mut self, col: usize, row: usize, value: T) {
        let i = self.index(col, row);
        self.data[i] = value;
    }

    /// A new grid of `f` applied to every element.
    pub fn map<U>(&self, f: impl FnMut(&T) -> U) -> Grid<U> {
        Grid {
            width: self.width,
            height: self.height,
            data: self.data.iter().map(f).collect(),
        }
    }
}

impl<T: Copy> Grid<T> {
    /// Element `(col, row)`, or `None` outside the grid.
    pub fn get(&self, col: usize, row: usize) -> Option<T> {
        self.get_ref(col, row).copied()
    }

    /// Element `(col, row)`; panics outside the grid.
    #[inline]
    pub fn at(&self, col: usize, row: usize) -> T {
        self.data[row * self.width + col]
    }
}

/// A binary mask: `true` inside the domain.
pub type Mask = Grid<bool>;

impl Grid<bool> {
    /// Number of pixels inside.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b).count()
    }

    /// Labels the 4-connected components of the mask, in raster order of their
    /// first pixel. Returns per pixel `Some(label)` inside, `None` outside, and
    /// the number of components.
    pub fn components(&self) -> (Grid<Option<u32>>, usize) {
        let (w, h) = (self.width, self.height);
        let mut labels: Grid<Option<u32>> = Grid::filled(w, h, None);
        let mut count = 0u32;
        let mut stack = Vec::new();
        for start in 0..w * h {
            if !self.data[start] || labels.data[start].is_some() {
                continue;
            }
            labels.data[start] = Some(count);
            stack.push(start);
            while let Some(i) = stack.pop() {
                let (col, row) = (i % w, i / w);
                let mut visit = |j: usize| {
                    if self.data[j] && labels.data[j].is_none() {
                        labels.data[j] = Some(count);
                        stack.push(j);
                    }
                };
                if col > 0 {
                    visit(i - 1);
                }
                if col + 1 < w {
                    visit(i + 1);
                }
                if row > 0 {
                    visit(i - w);
                }
                if row + 1 < h {
                    visit(i + w);
                }
            }
            count += 1;
        }
        (labels, count as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_vec_checks_length() {
        assert!(Grid::from_vec(2, 2, vec![0; 3]).is_err());
        let g = Grid::from_vec(2, 2, vec![1, 2, 3, 4]).unwrap();
        assert_eq!(g.at(1, 0), 2);
        assert_eq!(g.at(0, 1), 3);
        assert_eq!(g.get(2, 0), None);
    }

    #[test]
    fn components_are_four_connected() {
        // Diagonal neighbours are separate components.
        #[rustfmt::skip]
        let m = Mask::from_vec(3, 3, vec![
            true, false, false,
            false, true, true,
            false, true, false,
        ]).unwrap();
        let (labels, n) = m.components();
        assert_eq!(n, 2);
        assert_eq!(labels.at(0, 0), Some(0));
        assert_eq!(labels.at(1, 1), Some(1));
        assert_eq!(labels.at(2, 1), Some(1));
        assert_eq!(labels.at(1, 2), Some(1));
        assert_eq!(labels.at(2, 2), None);
        assert_eq!(m.count(), 4);
    }
}
