safety: 1
name: broken
levels:
  - {name: off, entry: [}
