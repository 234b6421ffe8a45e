devices: &a [*a]
