// The AXI4-Lite register slave of gng_loop: the bus on one side, a register-file port on the other.
// Writes: AW and W are accepted independently (AXI lets either lead by any number of cycles); each is
// held in its own register until the other has arrived and the B channel is free, then `wr_en` pulses
// for one cycle with `wr_addr` / `wr_data` (from the held register or straight from the bus when it
// arrives in that cycle) and one BRESP (OKAY) follows. The readies depend only on the holding
// registers, never on a valid, so neither order and no BREADY low loses a write.
// Reads: single beat; ARREADY whenever the previous response is gone or leaving this cycle; `rd_addr` is
// the bus's ARADDR, and the top's `rd_data` for it is registered into RDATA as the read is accepted
// (`rd_en`), then held until RREADY.
// Registers are written whole (WSTRB is not used) and every response is OKAY.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_axil_regs #(
    parameter ADDR_BITS = 8         // byte address width of the register window: 3..16 (word registers)
) (
    input  wire                 clk,
    input  wire                 rst,
    input  wire [ADDR_BITS-1:0] s_axil_awaddr,
    input  wire                 s_axil_awvalid,
    output wire                 s_axil_awready,
    input  wire [31:0]          s_axil_wdata,
    /* verilator lint_off UNUSEDSIGNAL */
    input  wire [3:0]           s_axil_wstrb,     // registers are written whole
    /* verilator lint_on UNUSEDSIGNAL */
    input  wire                 s_axil_wvalid,
    output wire                 s_axil_wready,
    output wire [1:0]           s_axil_bresp,
    output reg                  s_axil_bvalid,
    input  wire                 s_axil_bready,
    input  wire [ADDR_BITS-1:0] s_axil_araddr,
    input  wire                 s_axil_arvalid,
    output wire                 s_axil_arready,
    output reg  [31:0]          s_axil_rdata,
    output wire [1:0]           s_axil_rresp,
    output reg                  s_axil_rvalid,
    input  wire                 s_axil_rready,
    // the register file: one write a cycle at most, one read a cycle at most
    output wire                 wr_en,
    output wire [ADDR_BITS-1:0] wr_addr,
    output wire [31:0]          wr_data,
    output wire                 rd_en,
    output wire [ADDR_BITS-1:0] rd_addr,
    input  wire [31:0]          rd_data
);
    generate
        if (ADDR_BITS < 3 || ADDR_BITS > 16) begin : g_bad_addr
            GNG_AXIL_REGS_ADDR_BITS_must_be_3_to_16 bad_parameter();
        end
        if (`GNG_WORD_BITS != 32) begin : g_bad_word
            GNG_AXIL_REGS_WORD_BITS_must_be_32_the_AXI4_Lite_data_width bad_parameter();
        end
    endgenerate

    assign s_axil_bresp = 2'b00;
    assign s_axil_rresp = 2'b00;

    // ---------------------------------------------------------------- write channels
    reg                 aw_held, w_held;
    reg [ADDR_BITS-1:0] aw_addr_r;
    reg [31:0]          w_data_r;
    assign s_axil_awready = !aw_held;
    assign s_axil_wready = !w_held;
    wire aw_have = aw_held || s_axil_awvalid;
    wire w_have = w_held || s_axil_wvalid;
    assign wr_en = aw_have && w_have && (!s_axil_bvalid || s_axil_bready);
    assign wr_addr = aw_held ? aw_addr_r : s_axil_awaddr;
    assign wr_data = w_held ? w_data_r : s_axil_wdata;

    always @(posedge clk) begin
        if (rst) begin
            aw_held <= 1'b0;
            w_held <= 1'b0;
            aw_addr_r <= {ADDR_BITS{1'b0}};
            w_data_r <= 32'd0;
            s_axil_bvalid <= 1'b0;
        end else begin
            if (wr_en) aw_held <= 1'b0;
            else if (s_axil_awvalid && !aw_held) begin
                aw_held <= 1'b1;
                aw_addr_r <= s_axil_awaddr;
            end
            if (wr_en) w_held <= 1'b0;
            else if (s_axil_wvalid && !w_held) begin
                w_held <= 1'b1;
                w_data_r <= s_axil_wdata;
            end
            if (s_axil_bvalid && s_axil_bready) s_axil_bvalid <= 1'b0;
            if (wr_en) s_axil_bvalid <= 1'b1;
        end
    end

    // ---------------------------------------------------------------- read channel
    assign s_axil_arready = !s_axil_rvalid || s_axil_rready;
    assign rd_en = s_axil_arvalid && s_axil_arready;
    assign rd_addr = s_axil_araddr;

    always @(posedge clk) begin
        if (rst) begin
            s_axil_rvalid <= 1'b0;
            s_axil_rdata <= 32'd0;
        end else begin
            if (s_axil_rvalid && s_axil_rready) s_axil_rvalid <= 1'b0;
            if (rd_en) begin
                s_axil_rvalid <= 1'b1;
                s_axil_rdata <= rd_data;
            end
        end
    end
endmodule
