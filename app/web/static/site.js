// Small progressive enhancements; every page works without them.
(function () {
  "use strict";
  var choice = document.querySelector("form.normal-choice select");
  if (choice) { choice.addEventListener("change", function () { choice.form.submit(); }); }
  document.querySelectorAll("button.print-button").forEach(function (button) {
    button.hidden = false;                       // shown only where the script runs
    button.addEventListener("click", function () { window.print(); });
  });
})();
