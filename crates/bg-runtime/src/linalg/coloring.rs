//! Column colouring: groups of columns sharing no row, one finite-difference rhs per group.

/// Curtis–Powell–Reid grouping: colours of the `n` columns such that no two
/// columns of one colour have an entry in the same row. Greedy, visiting
/// columns in `order`; returns the colour of each column and the number of
/// colours.
pub fn color_columns(n: usize, pattern: &[(usize, usize)], order: &[usize]) -> (Vec<usize>, usize) {
    let mut row_cols: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut col_rows: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(i, j) in pattern {
        row_cols[i].push(j);
        col_rows[j].push(i);
    }
    let mut color = vec![usize::MAX; n];
    let mut stamp: Vec<usize> = Vec::new(); // stamp[c] = last column forbidding colour c
    let mut ncolors = 0;
    for &j in order {
        for &r in &col_rows[j] {
            for &c in &row_cols[r] {
                let k = color[c];
                if k != usize::MAX {
                    stamp[k] = j;
                }
            }
        }
        let k = (0..ncolors).find(|&k| stamp[k] != j).unwrap_or_else(|| {
            stamp.push(usize::MAX);
            ncolors += 1;
            ncolors - 1
        });
        color[j] = k;
    }
    (color, ncolors)
}
