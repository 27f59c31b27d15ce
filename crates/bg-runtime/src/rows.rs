//! [`Rows`]: equal-length rows of `f64` in one buffer, the storage of a
//! [`crate::Trajectory`]'s states and outputs (one allocation for the whole
//! run instead of one per sample).

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::ops::Index;

/// Rows of equal width, stored row after row in one `Vec<f64>`. Indexing
/// gives a row as a slice; it iterates like a `Vec<Vec<f64>>` would, and
/// serialises as one (a sequence of sequences).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Rows {
    data: Vec<f64>,
    width: usize,
    len: usize,
}

impl Rows {
    /// No rows, of width `width`.
    pub fn new(width: usize) -> Self {
        Rows {
            data: Vec::new(),
            width,
            len: 0,
        }
    }

    /// The number of rows.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The length of every row.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Append a row. The first row of an empty `Rows` sets the width.
    ///
    /// # Panics
    /// When `row` is not as long as the rows already there.
    pub fn push(&mut self, row: &[f64]) {
        if self.len == 0 {
            self.width = row.len();
        }
        assert_eq!(row.len(), self.width, "rows must have equal width");
        self.data.extend_from_slice(row);
        self.len += 1;
    }

    /// Room for `rows` more rows.
    pub fn reserve(&mut self, rows: usize) {
        self.data.reserve(rows * self.width);
    }

    /// Row `k`, if there is one.
    pub fn get(&self, k: usize) -> Option<&[f64]> {
        (k < self.len).then(|| &self.data[k * self.width..(k + 1) * self.width])
    }

    /// The first row.
    pub fn first(&self) -> Option<&[f64]> {
        self.get(0)
    }

    /// The last row.
    pub fn last(&self) -> Option<&[f64]> {
        self.len.checked_sub(1).and_then(|k| self.get(k))
    }

    /// The rows in order.
    pub fn iter(&self) -> RowIter<'_> {
        RowIter {
            rows: self,
            front: 0,
            back: self.len,
        }
    }

    /// The rows copied out, one `Vec` each.
    pub fn to_vecs(&self) -> Vec<Vec<f64>> {
        self.iter().map(<[f64]>::to_vec).collect()
    }

    /// All values, row after row.
    pub fn as_flat(&self) -> &[f64] {
        &self.data
    }
}

impl Index<usize> for Rows {
    type Output = [f64];

    fn index(&self, k: usize) -> &[f64] {
        assert!(k < self.len, "row {k} of {}", self.len);
        &self.data[k * self.width..(k + 1) * self.width]
    }
}

impl From<Vec<Vec<f64>>> for Rows {
    /// # Panics
    /// When the rows differ in length.
    fn from(v: Vec<Vec<f64>>) -> Self {
        let mut r = Rows::new(v.first().map_or(0, Vec::len));
        for row in &v {
            r.push(row);
        }
        r
    }
}

impl PartialEq<Vec<Vec<f64>>> for Rows {
    fn eq(&self, other: &Vec<Vec<f64>>) -> bool {
        self.len == other.len() && self.iter().zip(other).all(|(a, b)| a == b.as_slice())
    }
}

impl PartialEq<Rows> for Vec<Vec<f64>> {
    fn eq(&self, other: &Rows) -> bool {
        other == self
    }
}

/// The iterator of [`Rows::iter`].
#[derive(Clone, Debug)]
pub struct RowIter<'a> {
    rows: &'a Rows,
    front: usize,
    back: usize,
}

impl<'a> Iterator for RowIter<'a> {
    type Item = &'a [f64];

    fn next(&mut self) -> Option<&'a [f64]> {
        if self.front == self.back {
            return None;
        }
        let w = self.rows.width;
        let r = &self.rows.data[self.front * w..(self.front + 1) * w];
        self.front += 1;
        Some(r)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.back - self.front;
        (n, Some(n))
    }
}

impl DoubleEndedIterator for RowIter<'_> {
    fn next_back(&mut self) -> Option<Self::Item> {
        if self.front == self.back {
            return None;
        }
        self.back -= 1;
        let w = self.rows.width;
        Some(&self.rows.data[self.back * w..(self.back + 1) * w])
    }
}

impl ExactSizeIterator for RowIter<'_> {}

impl<'a> IntoIterator for &'a Rows {
    type Item = &'a [f64];
    type IntoIter = RowIter<'a>;

    fn into_iter(self) -> RowIter<'a> {
        self.iter()
    }
}

impl Serialize for Rows {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.iter())
    }
}

impl<'de> Deserialize<'de> for Rows {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<Vec<f64>>::deserialize(d)?;
        if let Some(bad) = v.iter().find(|r| r.len() != v[0].len()) {
            return Err(serde::de::Error::custom(format!(
                "rows of unequal length ({} and {})",
                v[0].len(),
                bad.len()
            )));
        }
        Ok(Rows::from(v))
    }
}

#[cfg(test)]
mod tests {
    use super::Rows;

    #[test]
    fn rows_index_iterate_and_round_trip_like_vecs() {
        let v = vec![vec![1.0, 2.0], vec![3.0, 4.0], vec![5.0, 6.0]];
        let r = Rows::from(v.clone());
        assert_eq!(r.len(), 3);
        assert_eq!(&r[1], &[3.0, 4.0]);
        assert_eq!(r.last(), Some(&[5.0, 6.0][..]));
        assert_eq!(r.get(3), None);
        assert_eq!(r.iter().next_back(), Some(&[5.0, 6.0][..]));
        assert_eq!(r.iter().rev().nth(2), Some(&[1.0, 2.0][..]));
        assert_eq!(r, v);
        assert_eq!(r.to_vecs(), v);
        let json = serde_json::to_string(&r).unwrap();
        assert_eq!(json, serde_json::to_string(&v).unwrap());
        let back: Rows = serde_json::from_str(&json).unwrap();
        assert_eq!(back, r);
        assert!(serde_json::from_str::<Rows>("[[1.0],[2.0,3.0]]").is_err());
        // rows of width 0 still count
        let mut e = Rows::new(0);
        e.push(&[]);
        e.push(&[]);
        assert_eq!(e.len(), 2);
        assert_eq!(e.iter().count(), 2);
        assert!(e[1].is_empty());
    }
}
