//! A synthetic forward-looking sonar.
