//! What each material does: the table the solvers and the tank read. A new
//! material is a variant of [`Material`] and a row in
//! [`crate::Params::material`] (with the parameters, which set it).

pub use crate::particles::Material;

/// The properties of one material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaterialProps {
    /// Density over the rest density: above 1 it sinks in water, below 1
    /// it floats (read by solvers with variable density: FLIP).
    pub density_ratio: f32,
    /// Its bodies are held together by springs (the `springs` crate).
    pub linked: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    #[test]
    fn jelly_is_linked_and_as_dense_as_its_setting_water_is_neither() {
        let mut params = Params::default();
        params.flip.jelly_density = 1.4;
        assert_eq!(
            params.material(Material::Water),
            MaterialProps {
                density_ratio: 1.0,
                linked: false
            }
        );
        assert_eq!(
            params.material(Material::Jelly),
            MaterialProps {
                density_ratio: 1.4,
                linked: true
            }
        );
    }
}
