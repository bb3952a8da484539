// GNG accelerator top: AXI4-Lite slave with the register map of hw/gng_spec.toml around gng_kernel.
// Any write while a command runs is dropped and sets CTRL.drop (sticky; write CTRL bit 4 to clear).
// The bus side is gng_axil_regs (AW and W independent, one BRESP a write, RREADY backpressure).
`timescale 1ns / 1ps
`include "gng_spec.vh"

module gng_accel #(
    parameter LANES = 16,           // distance lanes: a power of two, 1..64 (checked in gng_kernel)
    parameter N_MAX = `GNG_N_MAX    // node slots: a power of two, LANES..2**MARK_ENTRY_BITS
) (
    input  wire        clk,
    input  wire        rst,
    input  wire [7:0]  s_axil_awaddr,
    input  wire        s_axil_awvalid,
    output wire        s_axil_awready,
    input  wire [31:0] s_axil_wdata,
    input  wire [3:0]  s_axil_wstrb,     // registers are written whole
    input  wire        s_axil_wvalid,
    output wire        s_axil_wready,
    output wire [1:0]  s_axil_bresp,
    output wire        s_axil_bvalid,
    input  wire        s_axil_bready,
    input  wire [7:0]  s_axil_araddr,
    input  wire        s_axil_arvalid,
    output wire        s_axil_arready,
    output wire [31:0] s_axil_rdata,
    output wire [1:0]  s_axil_rresp,
    output wire        s_axil_rvalid,
    input  wire        s_axil_rready,
    output wire        irq
);
    localparam CW = `GNG_COORD_BITS;
    localparam EW = `GNG_ERR_BITS;
    localparam RW = `GNG_RATE_BITS;
    localparam DW = `GNG_DIST2_BITS;

    reg [31:0] cmd_r, arg0, arg1, arg2, arg3;
    reg [`GNG_N_ACTIVE_BITS-1:0] n_active;
    reg [RW-1:0] rate_win, rate_neigh, decay;
    reg [DW-1:0] min_dist2;
    reg        kstart, ap_done, drop;
    reg        mark_push, mark_kill;
    reg        mark_chk;    // a mark word written last cycle: its overflow is flagged now (a register off the path)
    reg [31:0] mark_word;

    wire        kbusy, kdone, kroot;
    reg         kd_pend;    // the kernel done, its root unit still running: ap_done when it is idle
    /* verilator lint_off UNUSEDSIGNAL */  // the host polls done: a search's early result is gng_loop_core's
    wire        kres;
    /* verilator lint_on UNUSEDSIGNAL */
    wire [4:0]  list_count;
    wire [31:0] cycles, res_win, res_max;
    wire [EW-1:0] res_maxerr, res_err;
    wire [`GNG_DSUM_BITS-1:0] dsum;
    wire [CW-1:0] res_x, res_y;
    wire        res_valid;
    wire        busy_any = kbusy | kstart | kd_pend | kroot;
    // list length once a push still in flight to the kernel has landed (the kernel clamps it)
    wire [5:0]  list_sum = {1'b0, list_count} + (mark_push ? {4'b0000, mark_word[`GNG_MARK_COUNT_LSB +: 2]} : 6'd0);

    gng_kernel #(.LANES(LANES), .N_MAX(N_MAX)) u_kernel (
        .clk(clk), .rst(rst), .start(kstart), .cmd(cmd_r),
        .arg0(arg0), .arg1(arg1), .arg2(arg2), .arg3(arg3),
        .n_active(n_active), .rate_win(rate_win), .rate_neigh(rate_neigh), .decay(decay),
        .min_dist2(min_dist2), .mark_push(mark_push), .mark_kill(mark_kill), .mark_late(1'b0),
        .mark_word(mark_word), .hold(1'b0),
        .busy(kbusy), .done(kdone), .res_ready(kres), .root_busy(kroot), .list_count(list_count), .cycles(cycles),
        .res_win(res_win), .res_max(res_max), .res_maxerr(res_maxerr), .dsum(dsum),
        .res_x(res_x), .res_y(res_y), .res_err(res_err), .res_valid(res_valid)
    );

    assign irq = ap_done;

    wire        wr_fire;
    wire [7:0]  waddr, raddr;
    wire [31:0] wdata;
    reg  [31:0] rmux;
    /* verilator lint_off UNUSEDSIGNAL */  // reads have no side effect here
    wire        rd_fire;
    /* verilator lint_on UNUSEDSIGNAL */
    gng_axil_regs #(.ADDR_BITS(8)) u_regs (
        .clk(clk), .rst(rst),
        .s_axil_awaddr(s_axil_awaddr), .s_axil_awvalid(s_axil_awvalid), .s_axil_awready(s_axil_awready),
        .s_axil_wdata(s_axil_wdata), .s_axil_wstrb(s_axil_wstrb), .s_axil_wvalid(s_axil_wvalid),
        .s_axil_wready(s_axil_wready), .s_axil_bresp(s_axil_bresp), .s_axil_bvalid(s_axil_bvalid),
        .s_axil_bready(s_axil_bready), .s_axil_araddr(s_axil_araddr), .s_axil_arvalid(s_axil_arvalid),
        .s_axil_arready(s_axil_arready), .s_axil_rdata(s_axil_rdata), .s_axil_rresp(s_axil_rresp),
        .s_axil_rvalid(s_axil_rvalid), .s_axil_rready(s_axil_rready),
        .wr_en(wr_fire), .wr_addr(waddr), .wr_data(wdata), .rd_en(rd_fire), .rd_addr(raddr), .rd_data(rmux));

    always @(posedge clk) begin
        if (rst) begin
            cmd_r <= 32'd0;
            arg0 <= 32'd0;
            arg1 <= 32'd0;
            arg2 <= 32'd0;
            arg3 <= 32'd0;
            n_active <= 16'd0;
            rate_win <= 0;
            rate_neigh <= 0;
            decay <= 0;
            min_dist2 <= 0;
            kstart <= 1'b0;
            ap_done <= 1'b0;
            kd_pend <= 1'b0;
            drop <= 1'b0;
            mark_push <= 1'b0;
            mark_kill <= 1'b0;
            mark_chk <= 1'b0;
            mark_word <= 32'd0;
        end else begin
            kstart <= 1'b0;
            mark_push <= 1'b0;
            mark_chk <= 1'b0;
            // entries beyond LIST_MAX are dropped: the cycle after the write, its push still in flight,
            // list_sum is the length it asks for; the flag is set before any read can see the list
            if (mark_chk && list_sum > `GNG_LIST_MAX) drop <= 1'b1;
            // a command is done when the kernel is and a search's root unit too (dsum final, the kernel free)
            if (kdone) kd_pend <= 1'b1;
            if ((kdone || kd_pend) && !kroot) begin
                ap_done <= 1'b1;
                kd_pend <= 1'b0;
            end
            if (wr_fire) begin
                if (waddr == `GNG_REG_CTRL) begin
                    if (wdata[`GNG_CTRL_DROP_BIT]) drop <= 1'b0;
                    if (wdata[`GNG_CTRL_START_BIT]) begin
                        if (busy_any) drop <= 1'b1;
                        else begin
                            kstart <= 1'b1;
                            ap_done <= 1'b0;
                        end
                    end
                end else if (busy_any) begin
                    drop <= 1'b1;
                end else begin
                    case (waddr)
                        `GNG_REG_CMD: cmd_r <= wdata;
                        `GNG_REG_CMD_GO: begin
                            cmd_r <= wdata;
                            kstart <= 1'b1;
                            ap_done <= 1'b0;
                        end
                        `GNG_REG_ARG0: arg0 <= wdata;
                        `GNG_REG_ARG1: arg1 <= wdata;
                        `GNG_REG_ARG2: arg2 <= wdata;
                        `GNG_REG_ARG3: arg3 <= wdata;
                        `GNG_REG_MARK_MOVE, `GNG_REG_MARK_KILL: begin
                            mark_push <= 1'b1;
                            mark_kill <= (waddr == `GNG_REG_MARK_KILL);
                            mark_word <= wdata;
                            mark_chk <= 1'b1;
                        end
                        `GNG_REG_N_ACTIVE: n_active <= wdata[`GNG_N_ACTIVE_BITS-1:0];
                        `GNG_REG_RATE_WIN: rate_win <= wdata[RW-1:0];
                        `GNG_REG_RATE_NEIGH: rate_neigh <= wdata[RW-1:0];
                        `GNG_REG_DECAY: decay <= wdata[RW-1:0];
                        `GNG_REG_MIN_DIST2_LO: min_dist2[31:0] <= wdata;
                        `GNG_REG_MIN_DIST2_HI: min_dist2[DW-1:32] <= wdata[DW-33:0];
                        default: ;
                    endcase
                end
            end
        end
    end

    always @* begin
        case (raddr)
            `GNG_REG_CTRL: rmux = {4'd0, res_win[`GNG_RES_SECOND_LSB +: `GNG_CTRL_INDEX_BITS],
                                   res_win[`GNG_CTRL_INDEX_BITS-1:0], 1'b0, res_win[`GNG_RES_FOUND_BIT],
                                   res_win[`GNG_RES_SKIP_BIT], drop, 1'b0, !busy_any, ap_done, busy_any};
            `GNG_REG_CYCLES: rmux = cycles;
            `GNG_REG_CMD: rmux = cmd_r;
            `GNG_REG_N_ACTIVE: rmux = {16'd0, n_active};
            `GNG_REG_RES_WIN: rmux = res_win;
            `GNG_REG_RES_MAX: rmux = res_max;
            `GNG_REG_RES_MAXERR: rmux = res_maxerr;
            `GNG_REG_RES_DSUM_LO: rmux = dsum[31:0];
            `GNG_REG_RES_DSUM_HI: rmux = {{(64-`GNG_DSUM_BITS){1'b0}}, dsum[`GNG_DSUM_BITS-1:32]};
            `GNG_REG_RES_X: rmux = {{(32-CW){1'b0}}, res_x};
            `GNG_REG_RES_Y: rmux = {{(32-CW){1'b0}}, res_y};
            `GNG_REG_RES_ERR: rmux = res_err;
            `GNG_REG_RES_NODE: rmux = {31'd0, res_valid};
            `GNG_REG_INFO: rmux = (N_MAX << `GNG_INFO_NMAX_LSB) | LANES;
            default: rmux = 32'd0;
        endcase
    end
endmodule
